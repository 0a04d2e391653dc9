# A test system with an angle state, every kind of noise entry and non-uniform
# distributions: the compiler must carry mixed moments E[x^a y^b v^c cos^d sin^e theta^f].
name: unicycle-test
horizon: {steps: 6, dt: 0.2}
states: [x, y, v, theta]
controls:
  a: {guess: 0.5}
  u: {guess: 0.3}
noise:
  wv: {dist: normal, mean: 0, std: 0.3}
  wth: {dist: beta, a: 1, b: 3}
  wx: {dist: laplace, loc: 0, scale: 0.02}
dynamics:
  x: x + dt*v*cos(theta) + wx
  y: y + dt*v*sin(theta)
  v: v + dt*(a + wv)
  theta: theta + dt*(u + wth)
initial:
  x: {dist: uniform, low: -0.05, high: 0.05}
  y: {dist: truncnormal, mean: 0, std: 0.05, low: -0.08, high: 0.1}
  v: {dist: gamma, shape: 2, scale: 0.1}
  theta: {dist: uniform, low: pi/3 - 0.1, high: pi/3 + 0.1}
parameters:
  r: {dist: uniform, low: 0.2, high: 0.3}
risk: 0.1
obstacles:
  - {name: post, p: (x - 0.3)**2 + (y - 0.6)**2 - r**2}
goal: {p: (x - 0.5)**2 + (y - 0.5)**2 - 0.5**2}
cost: {stage: a**2 + u**2}
