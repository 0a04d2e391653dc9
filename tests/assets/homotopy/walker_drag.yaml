# A double integrator with drag past a walker that crosses its path (the obstacle moves with
# t), U-shaped beta noise on one axis, risk 0.001: before or behind the walker.
name: walker-drag
horizon: {steps: 30, dt: 0.1}
states: [x, y, vx, vy]
controls:
  ax: {low: -3, high: 3}
  ay: {low: -3, high: 3}
noise:
  wx: {dist: normal, mean: 0, std: 0.1}
  wy: {dist: beta, a: 0.4, b: 0.4, low: -0.1, high: 0.2}
dynamics:
  x: x + dt*vx
  y: y + dt*vy
  vx: 0.95*vx + dt*(ax + wx)
  vy: 0.95*vy + dt*(ay + wy)
initial:
  x: {dist: normal, mean: 0, std: 0.02}
  y: {dist: normal, mean: 0, std: 0.02}
  vx: {dist: normal, mean: 0.5, std: 0.01}
  vy: {dist: constant, value: 0}
parameters:
  c: {dist: normal, mean: 0, std: 0.02}
risk: 0.001
obstacles:
  - name: walker
    p: (x - 1.5)**2 + (y - 1.0 + 0.6*t + c)**2 - 0.2**2
goal: {p: (x - 3)**2 + y**2 - 0.3**2, risk: 0.05}
cost: {stage: ax**2 + ay**2}
