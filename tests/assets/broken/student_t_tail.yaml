name: base
horizon: {steps: 5, dt: 0.1}
states: [x, y]
controls:
  v: {low: 0}
  theta: {}
noise:
  wv: {dist: student_t, df: 3.5, scale: 0.1}
dynamics:
  x: x + dt*(v + wv)*cos(theta)
  y: y + dt*(v + wv)*sin(theta)
initial:
  x: {dist: uniform, low: -0.1, high: 0.1}
  y: {dist: uniform, low: -0.1, high: 0.1}
parameters:
  r: {dist: uniform, low: 0.2, high: 0.3}
risk: 0.1
bound: vp
obstacles:
  - {name: post, p: (x - 0.5)**2 + (y - 0.5)**2 - r**2}
goal: {p: (x - 1)**2 + (y - 1)**2 - 0.3**2}
cost: {stage: v**2 + theta**2}
