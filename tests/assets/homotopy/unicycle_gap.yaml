# A unicycle through the 0.46 m gap between two uncertain disks, 300 m north of the origin,
# beta speed noise, a heading that starts 0.3 rad off the line to the goal.
name: unicycle-gap
horizon: {steps: 24, dt: 0.12}
states: [x, y, theta]
controls:
  v: {low: 0, high: 2.5, guess: 0.9}
  omega: {low: -2.5, high: 2.5}
noise:
  wv: {dist: beta, a: 2, b: 5, low: -0.1, high: 0.2}
  wom: {dist: normal, mean: 0, std: 0.04}
dynamics:
  x: x + dt*(v + wv)*cos(theta)
  y: y + dt*(v + wv)*sin(theta)
  theta: theta + dt*(omega + wom)
initial:
  x: {dist: normal, mean: 0, std: 0.02}
  y: {dist: normal, mean: 300, std: 0.02}
  theta: {dist: uniform, low: 0.25, high: 0.35}
parameters:
  d: {dist: uniform, low: -0.02, high: 0.02}
risk: 0.1
obstacles:
  - name: upper
    p: (x - 1.2)**2 + (y - 300.45 - d)**2 - 0.22**2
  - name: lower
    p: (x - 1.2)**2 + (y - 299.55 + d)**2 - 0.22**2
goal: {p: (x - 2.4)**2 + (y - 300)**2 - 0.3**2, risk: 0.1}
cost: {stage: v**2 + 0.5*omega**2}
