# A unicycle on a map 5 km east, 3 km south of the origin: a post right on the straight
# path to the goal, heavy-tailed speed noise (Laplace), a tiny per-step risk.
name: far-unicycle-post
horizon: {steps: 20, dt: 0.15}
states: [x, y, theta]
controls:
  v: {low: 0, high: 2, guess: 0.8}
  omega: {low: -2, high: 2}
noise:
  wv: {dist: laplace, loc: 0, scale: 0.05}
  wom: {dist: uniform, low: -0.1, high: 0.1}
dynamics:
  x: x + dt*(v + wv)*cos(theta)
  y: y + dt*(v + wv)*sin(theta)
  theta: theta + dt*(omega + wom)
initial:
  x: {dist: normal, mean: 5000, std: 0.02}
  y: {dist: normal, mean: -3000, std: 0.02}
  theta: {dist: normal, mean: 0, std: 0.02}
parameters:
  c: {dist: beta, a: 2, b: 2, low: -0.03, high: 0.03}
risk: 0.005
obstacles:
  - name: post
    p: (x - 5001.2 - c)**2 + (y + 3000)**2 - 0.2**2
goal: {p: (x - 5002.4)**2 + (y + 3000)**2 - 0.3**2, risk: 0.1}
cost: {stage: v**2 + 0.5*omega**2}
