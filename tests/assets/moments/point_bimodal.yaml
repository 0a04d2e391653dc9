# A point robot with velocity control, U-shaped (bimodal) beta noise on x and Laplace noise
# on y, past a post of uncertain radius below the straight line. The noise is not unimodal,
# so VP would assume what is false; the moments bound assumes nothing.
name: point-bimodal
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
  x: {dist: uniform, low: -0.03, high: 0.03}
  y: {dist: uniform, low: -0.03, high: 0.03}
parameters:
  r: {dist: uniform, low: 0.2, high: 0.25}
risk: 0.01
bound: moments
obstacles:
  - name: post
    p: (x - 0.9)**2 + (y + 0.28)**2 - r**2
goal: {p: (x - 1.8)**2 + y**2 - 0.25**2, risk: 0.1}
cost: {stage: vx**2 + vy**2}
