# A unicycle past two posts in a row on the straight line: four ways round (left or right
# of each), two of them slaloms.
name: unicycle-two-posts
horizon: {steps: 24, dt: 0.15}
states: [x, y, theta]
controls:
  v: {low: 0, high: 2, guess: 0.8}
  omega: {low: -2.5, high: 2.5}
noise:
  wv: {dist: normal, mean: 0, std: 0.08}
  wom: {dist: normal, mean: 0, std: 0.08}
dynamics:
  x: x + dt*(v + wv)*cos(theta)
  y: y + dt*(v + wv)*sin(theta)
  theta: theta + dt*(omega + wom)
initial:
  x: {dist: normal, mean: 0, std: 0.02}
  y: {dist: normal, mean: 0, std: 0.02}
  theta: {dist: normal, mean: 0, std: 0.02}
parameters:
  c: {dist: beta, a: 2, b: 2, low: -0.03, high: 0.03}
risk: 0.05
obstacles:
  - name: post1
    p: (x - 0.9 - c)**2 + y**2 - 0.15**2
  - name: post2
    p: (x - 1.9 + c)**2 + y**2 - 0.15**2
goal: {p: (x - 2.8)**2 + y**2 - 0.25**2, risk: 0.1}
cost: {stage: v**2 + 0.5*omega**2}
