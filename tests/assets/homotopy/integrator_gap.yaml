# A double integrator through the gap between two walls (the straight line runs through
# the gap, crossing neither): through the gap, or round one wall.
name: integrator-gap
horizon: {steps: 20, dt: 0.1}
states: [x, y, vx, vy]
controls:
  ax: {low: -4, high: 4}
  ay: {low: -4, high: 4}
noise:
  wx: {dist: normal, mean: 0, std: 0.04}
  wy: {dist: normal, mean: 0, std: 0.04}
dynamics:
  x: x + dt*vx
  y: y + dt*vy
  vx: vx + dt*(ax + wx)
  vy: vy + dt*(ay + wy)
initial:
  x: {dist: normal, mean: 0, std: 0.01}
  y: {dist: normal, mean: 0, std: 0.01}
  vx: {dist: constant, value: 0}
  vy: {dist: constant, value: 0}
parameters:
  g: {dist: uniform, low: -0.01, high: 0.01}
risk: 0.05
obstacles:
  - name: upper
    p: (x - 1)**2/0.1**2 + (y - 0.45 - g)**2/0.3**2 - 1
  - name: lower
    p: (x - 1)**2/0.1**2 + (y + 0.45 - g)**2/0.3**2 - 1
goal: {p: (x - 2)**2 + y**2 - 0.2**2, risk: 0.1}
cost: {stage: ax**2 + ay**2}
