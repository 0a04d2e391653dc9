# A double integrator in metres far from the origin, 60 steps, Laplace acceleration noise,
# an uncertain post just off the straight line to the goal.
name: integrator-far
horizon: {steps: 60, dt: 0.05}
states: [x, y, vx, vy]
controls:
  ax: {low: -6, high: 6}
  ay: {low: -6, high: 6}
noise:
  wx: {dist: laplace, loc: 0, scale: 0.04}
  wy: {dist: laplace, loc: 0, scale: 0.04}
dynamics:
  x: x + dt*vx
  y: y + dt*vy
  vx: vx + dt*(ax + wx)
  vy: vy + dt*(ay + wy)
initial:
  x: {dist: normal, mean: 4200, std: 0.01}
  y: {dist: normal, mean: -1300, std: 0.01}
  vx: {dist: uniform, low: -0.01, high: 0.01}
  vy: {dist: uniform, low: -0.01, high: 0.01}
parameters:
  cx: {dist: uniform, low: -0.02, high: 0.02}
  cy: {dist: uniform, low: -0.02, high: 0.02}
risk: 0.05
bound: cantelli
obstacles:
  - name: post
    p: (x - 4201 - cx)**2 + (y + 1300.15 - cy)**2 - 0.25**2
goal: {p: (x - 4202)**2 + (y + 1300)**2 - 0.2**2, risk: 0.1}
cost: {stage: ax**2 + ay**2}
