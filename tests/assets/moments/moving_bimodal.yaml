# A point robot in a map frame crosses the path of an obstacle moving across it; the start is
# spread U-shaped (beta 0.3, 0.3) across the path, the noise Laplace and normal; no bound named
# (the default: moments, order auto).
name: moving-bimodal
horizon: {steps: 20, dt: 0.1}
states: [x, y]
controls:
  vx: {low: -2, high: 2, guess: 1.0}
  vy: {low: -2, high: 2}
noise:
  wx: {dist: laplace, loc: 0, scale: 0.05}
  wy: {dist: normal, mean: 0, std: 0.05}
dynamics:
  x: x + dt*(vx + wx)
  y: y + dt*(vy + wy)
initial:
  x: {dist: uniform, low: 412.95, high: 413.05}
  y: {dist: beta, a: 0.3, b: 0.3, low: -2210.1, high: -2209.9}
parameters:
  c: {dist: normal, mean: 0, std: 0.02}
risk: 0.01
obstacles:
  - name: crossing
    p: (x - 414 - c)**2 + (y + 2211 - 1.0*t)**2 - 0.25**2
goal: {p: (x - 415)**2 + (y + 2210)**2 - 0.35**2, risk: 0.05}
cost: {stage: vx**2 + vy**2}
