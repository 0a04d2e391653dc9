# A unicycle at (3000, 700) m driving 3 m east past a post of uncertain radius right on
# the straight line, heavy-tailed speed noise (Laplace), beta heading noise.
name: far-post
horizon: {steps: 16, dt: 0.25}
states: [x, y, th]
controls:
  v: {low: 0, high: 3, guess: 0.75}
  om: {low: -1.5, high: 1.5}
noise:
  wv: {dist: laplace, loc: 0, scale: 0.05}
  wth: {dist: beta, a: 2, b: 2, low: -0.05, high: 0.05}
dynamics:
  x: x + dt*(v + wv)*cos(th)
  y: y + dt*(v + wv)*sin(th)
  th: th + dt*om + wth
initial:
  x: {dist: normal, mean: 3000, std: 0.03}
  y: {dist: normal, mean: 700, std: 0.03}
  th: {dist: normal, mean: 0, std: 0.01}
parameters:
  r: {dist: uniform, low: 0.25, high: 0.35}
risk: 0.02
obstacles:
  - name: post
    p: (x - 3001.5)**2 + (y - 700)**2 - r**2
goal: {p: (x - 3003)**2 + (y - 700)**2 - 0.3**2, risk: 0.1}
cost: {stage: v**2 + om**2}
