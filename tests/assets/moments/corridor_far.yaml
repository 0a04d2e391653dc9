# A double integrator 3 km east and 1.5 km south of the origin, in metres: a crate of
# lognormal radius and beta-spread offset crosses the corridor, Laplace and gamma noise.
# Its controls move only the means (riskplan.compile.spread); at order 4 its basis holds
# 415 moments, more than auto takes (250), and single shooting runs through the means.
name: corridor-far
horizon: {steps: 15, dt: 0.4}
states: [px, py, vx, vy]
controls:
  ax: {low: -2, high: 2}
  ay: {low: -2, high: 2}
noise:
  wx: {dist: laplace, loc: 0, scale: 0.05}
  wy: {dist: gamma, shape: 2, scale: 0.03}
dynamics:
  px: px + dt*vx
  py: py + dt*vy
  vx: vx + dt*(ax + wx)
  vy: vy + dt*(ay + wy - 0.06)
initial:
  px: {dist: normal, mean: 3000, std: 0.1}
  py: {dist: uniform, low: -1500.2, high: -1499.8}
  vx: {dist: constant, value: 0}
  vy: {dist: constant, value: 0}
parameters:
  r: {dist: lognormal, mu: -0.7, sigma: 0.1}
  s: {dist: beta, a: 0.4, b: 0.4}
risk: 0.01
obstacles:
  - name: crate
    p: (px - 3006)**2 + (py + 1500 - 4 + 1.2*t + 0.5*s)**2 - (1.0 + r)**2
  - name: wall_south
    p: (py + 1500 + 3)**2 / 4 + (px - 3006)**2/9 - 1
goal: {p: (px - 3012)**2 + (py + 1500)**2 - 2.0**2, risk: 0.05}
cost: {stage: ax**2 + ay**2}
