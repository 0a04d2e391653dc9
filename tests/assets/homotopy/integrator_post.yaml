# A double integrator with a round post (uncertain centre) on the straight line to the goal.
name: integrator-post
horizon: {steps: 20, dt: 0.1}
states: [x, y, vx, vy]
controls:
  ax: {low: -4, high: 4}
  ay: {low: -4, high: 4}
noise:
  wx: {dist: normal, mean: 0, std: 0.05}
  wy: {dist: normal, mean: 0, std: 0.05}
dynamics:
  x: x + dt*vx
  y: y + dt*vy
  vx: vx + dt*(ax + wx)
  vy: vy + dt*(ay + wy)
initial:
  x: {dist: normal, mean: 0, std: 0.01}
  y: {dist: normal, mean: 0, std: 0.01}
  vx: {dist: uniform, low: -0.01, high: 0.01}
  vy: {dist: uniform, low: -0.01, high: 0.01}
parameters:
  cx: {dist: uniform, low: -0.02, high: 0.02}
  cy: {dist: uniform, low: -0.02, high: 0.02}
risk: 0.05
obstacles:
  - name: post
    p: (x - 1 - cx)**2 + (y - cy)**2 - 0.2**2
goal: {p: (x - 2)**2 + y**2 - 0.2**2, risk: 0.1}
cost: {stage: ax**2 + ay**2}
