# A unicycle and a post just above the straight line, heavy-tailed noise on the speed:
# passing below is cheaper, and the straight-line guess sits just on the wrong side.
name: unicycle-offset-post
horizon: {steps: 20, dt: 0.15}
states: [x, y, theta]
controls:
  v: {low: 0, high: 2, guess: 0.7}
  omega: {low: -2, high: 2}
noise:
  wv: {dist: laplace, loc: 0, scale: 0.07}
  wom: {dist: normal, mean: 0, std: 0.1}
dynamics:
  x: x + dt*(v + wv)*cos(theta)
  y: y + dt*(v + wv)*sin(theta)
  theta: theta + dt*(omega + wom)
initial:
  x: {dist: normal, mean: 0, std: 0.02}
  y: {dist: normal, mean: 0, std: 0.02}
  theta: {dist: normal, mean: 0, std: 0.02}
parameters:
  cy: {dist: uniform, low: 0.03, high: 0.07}
risk: 0.05
obstacles:
  - name: post
    p: (x - 1)**2 + (y - cy)**2 - 0.2**2
goal: {p: (x - 2)**2 + y**2 - 0.3**2, risk: 0.1}
cost: {stage: v**2 + 0.5*omega**2}
