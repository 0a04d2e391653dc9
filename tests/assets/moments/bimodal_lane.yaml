# A point robot drives 3 m along a lane past a pedestrian who is either on the left side
# (probability 0.6) or on the right (0.4): a bimodal parameter. The gusts it meets are
# bimodal too (a mixture of two normals).
name: bimodal-lane
horizon: {steps: 12, dt: 0.25}
states: [x, y]
controls:
  vx: {low: -2, high: 2, guess: 1}
  vy: {low: -2, high: 2}
noise:
  gx: {dist: normal, mean: 0, std: 0.02}
  gy: {dist: mixture, weights: [0.5, 0.5], components: [{dist: normal, mean: -0.03, std: 0.01}, {dist: normal, mean: 0.03, std: 0.01}]}
dynamics:
  x: x + dt*vx + 0.25*gx
  y: y + dt*vy + 0.25*gy
initial:
  x: {dist: normal, mean: 0, std: 0.02}
  y: {dist: normal, mean: 0, std: 0.02}
parameters:
  py: {dist: mixture, weights: [0.6, 0.4], components: [{dist: normal, mean: 0.45, std: 0.04}, {dist: normal, mean: -0.45, std: 0.04}]}
risk: 0.01
obstacles:
  - name: pedestrian
    p: (x - 1.5)**2 + (y - py)**2 - 0.25**2
goal: {p: (x - 3)**2 + y**2 - 0.3**2, risk: 0.05}
cost: {stage: vx**2 + vy**2}
