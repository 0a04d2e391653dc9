# A point 10 km out over 40 steps, a rock on the straight path and a wall beyond it, gamma
# and Laplace noise, risk 0.001 at order 8: the usual starts end at plans certification
# refuses; the start from the order-4 plan is certified.
name: point-far-tiny
horizon: {steps: 40, dt: 0.125}
states: [x, y]
controls:
  vx: {low: -2, high: 2}
  vy: {low: -2, high: 2}
noise:
  wx: {dist: gamma, shape: 2, scale: 0.02, loc: -0.04}
  wy: {dist: laplace, loc: 0, scale: 0.02}
dynamics:
  x: x + dt*vx + 0.1*wx
  y: y + dt*vy + 0.1*wy
initial:
  x: {dist: uniform, low: 9999.98, high: 10000.02}
  y: {dist: uniform, low: 4999.98, high: 5000.02}
parameters:
  r1: {dist: uniform, low: 0.25, high: 0.3}
  cy: {dist: normal, mean: 0, std: 0.02}
risk: 0.001
obstacles:
  - name: rock
    p: (x - 10001.2)**2 + (y - 5000 - cy)**2 - r1**2
  - name: wall
    p: ((x - 10002.6)/0.1)**2 + ((y - 5000.4)/0.5)**2 - 1
goal: {p: (x - 10004)**2 + (y - 5000)**2 - 0.3**2, risk: 0.01}
cost: {stage: vx**2 + vy**2}
