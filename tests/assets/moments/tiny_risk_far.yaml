# A point robot 3 km out, a post of uncertain radius right on the straight path, heavy-tailed
# and U-shaped noise, and a tiny collision risk: no bound named (the default: moments).
name: tiny-risk-post
horizon: {steps: 15, dt: 0.1}
states: [x, y]
controls:
  vx: {low: -3, high: 3, guess: 1.4}
  vy: {low: -3, high: 3}
noise:
  wx: {dist: laplace, loc: 0, scale: 0.1}
  wy: {dist: beta, a: 0.4, b: 0.4, low: -0.15, high: 0.15}
dynamics:
  x: x + dt*(vx + wx)
  y: y + dt*(vy + wy)
initial:
  x: {dist: uniform, low: 2999.97, high: 3000.03}
  y: {dist: uniform, low: -800.03, high: -799.97}
parameters:
  r: {dist: uniform, low: 0.18, high: 0.22}
risk: 0.001
obstacles:
  - name: post
    p: (x - 3001.0)**2 + (y + 800.0)**2 - r**2
goal: {p: (x - 3002.0)**2 + (y + 800)**2 - 0.3**2, risk: 0.1}
cost: {stage: vx**2 + vy**2}
