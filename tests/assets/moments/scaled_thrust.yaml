# A double integrator whose accelerations are scaled by noise (a thrust error: no fixed
# spread, so the general moment budget gives its post two moments of q), a post on the path.
name: scaled-thrust
horizon: {steps: 20, dt: 0.1}
states: [x, y, vx, vy]
controls:
  ax: {low: -4, high: 4}
  ay: {low: -4, high: 4}
noise:
  gx: {dist: uniform, low: 0.8, high: 1.2}
  gy: {dist: gamma, shape: 20, scale: 0.05}
dynamics:
  x: x + dt*vx
  y: y + dt*vy
  vx: vx + dt*ax*gx
  vy: vy + dt*ay*gy
initial:
  x: {dist: normal, mean: 0, std: 0.01}
  y: {dist: normal, mean: 0, std: 0.01}
  vx: {dist: constant, value: 0}
  vy: {dist: constant, value: 0}
parameters:
  r: {dist: uniform, low: 0.15, high: 0.2}
risk: 0.02
obstacles:
  - name: post
    p: (x - 1)**2 + y**2 - r**2
goal: {p: (x - 2)**2 + y**2 - 0.2**2, risk: 0.1}
cost: {stage: ax**2 + ay**2}
