# point_bimodal moved 2 km east and 500 m south, in metres: the same plan is expected.
name: point-bimodal-shifted
horizon: {steps: 12, dt: 0.1}
states: [x, y]
controls:
  vx: {low: -3, high: 3, guess: 1.5}
  vy: {low: -3, high: 3}
noise:
  wx: {dist: beta, a: 0.5, b: 0.5}
  wy: {dist: laplace, loc: 0, scale: 0.1}
dynamics:
  x: x + dt*(vx + 0.8*(wx - 0.5))
  y: y + dt*(vy + wy)
initial:
  x: {dist: uniform, low: 1999.97, high: 2000.03}
  y: {dist: uniform, low: -500.03, high: -499.97}
parameters:
  r: {dist: uniform, low: 0.2, high: 0.25}
risk: 0.01
bound: moments
obstacles:
  - name: post
    p: (x - 2000.9)**2 + (y + 500.28)**2 - r**2
goal: {p: (x - 2001.8)**2 + (y + 500)**2 - 0.25**2, risk: 0.1}
cost: {stage: vx**2 + vy**2}
