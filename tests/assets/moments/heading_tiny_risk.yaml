# A unicycle in UTM coordinates (x 512 km, y 4,100 km), Laplace speed noise, uniform heading
# noise, a post of beta-distributed radius on the straight path 1.5 m ahead, the goal 3 m
# ahead, obstacle risk 0.001. Two moments of q certify no plan; at order 4 the error estimate
# of E[q^4] (moments of sin and cos of the heading to the power 8, whose transition cancels
# in sin^2 = 1 - cos^2) leaves the goal's Hankel matrix not positive definite at every plan
# tried, so its certified bound comes from two moments (riskplan.solve.usable).
name: heading-tiny-risk
horizon: {steps: 16, dt: 0.25}
states: [x, y, th]
controls:
  v: {low: 0, high: 1.5, guess: 0.8}
  om: {low: -1, high: 1}
noise:
  wv: {dist: laplace, loc: 0, scale: 0.03}
  wth: {dist: uniform, low: -0.03, high: 0.03}
dynamics:
  x: x + dt*(v + wv)*cos(th)
  y: y + dt*(v + wv)*sin(th)
  th: th + dt*om + wth
initial:
  x: {dist: uniform, low: 512000.00, high: 512000.04}
  y: {dist: uniform, low: 4100000.00, high: 4100000.04}
  th: {dist: normal, mean: 0, std: 0.01}
parameters:
  r: {dist: beta, a: 2, b: 5, low: 0.15, high: 0.3}
risk: 0.001
obstacles:
  - name: post
    p: (x - 512001.5)**2 + (y - 4100000.02)**2 - r**2
goal: {p: (x - 512003)**2 + (y - 4100000.02)**2 - 0.5**2, risk: 0.1}
cost: {stage: v**2 + om**2}
