# A unicycle over 48 steps (not a multiple of the coarse horizon's 10) with beta-distributed
# speed noise, past an ellipse below the straight line and a disk above it that moves.
name: unicycle-long
horizon: {steps: 48, dt: 0.0625}
states: [x, y, theta]
controls:
  v: {low: 0, high: 2, guess: 0.7}
  omega: {low: -2, high: 2}
noise:
  wv: {dist: beta, a: 2, b: 5}
  wom: {dist: uniform, low: -0.1, high: 0.1}
dynamics:
  x: x + dt*(v + 0.3*wv - 0.3*2/7)*cos(theta)
  y: y + dt*(v + 0.3*wv - 0.3*2/7)*sin(theta)
  theta: theta + dt*(omega + wom)
initial:
  x: {dist: uniform, low: -0.02, high: 0.02}
  y: {dist: uniform, low: -0.02, high: 0.02}
  theta: {dist: normal, mean: 0, std: 0.02}
parameters:
  c: {dist: uniform, low: -0.03, high: 0.03}
risk: 0.05
# VP: with the default moments bound (two moments here, Cantelli's rows) the fine solve from
# the coarse plan ends in a local optimum 0.3% above the one from the usual start (28.659
# against 28.565); with VP both reach the same plan
bound: vp
obstacles:
  - name: ellipse
    p: (x - 1 - c)**2/0.3**2 + (y + 0.22)**2/0.15**2 - 1
  - name: mover
    p: (x - 2.2 + 0.4*t)**2 + (y - 0.45)**2 - 0.2**2
goal: {p: (x - 2.5)**2 + y**2 - 0.3**2, risk: 0.1}
cost: {stage: v**2 + 0.5*omega**2}
