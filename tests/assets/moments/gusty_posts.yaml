# A double integrator 350 km / 5,200 km out, a heavy-tailed (lognormal) gust along x, two
# posts in a row at risk 1e-4 each, the goal 4 m ahead. At order 4 the cheapest start's plan
# misses the posts' risk by its error estimate: solved again from its iterate and multipliers
# with the margin widened to cover that error, or, where IPOPT stops at a plan the bound
# certifies, that plan: reported as solved (not "no plan found that the bound certifies").
name: gusty-posts
horizon: {steps: 20, dt: 0.2}
states: [x, y, vx, vy]
controls:
  ax: {low: -3, high: 3}
  ay: {low: -3, high: 3}
noise:
  gx: {dist: lognormal, mu: -4, sigma: 0.8}
  gy: {dist: normal, mean: 0, std: 0.03}
dynamics:
  x: x + dt*vx
  y: y + dt*vy
  vx: vx + dt*(ax + gx)
  vy: vy + dt*(ay + gy)
initial:
  x: {dist: normal, mean: 350000, std: 0.02}
  y: {dist: normal, mean: 5200000, std: 0.02}
  vx: {dist: constant, value: 0}
  vy: {dist: constant, value: 0}
parameters:
  c1: {dist: uniform, low: -0.02, high: 0.02}
risk: 0.0001
obstacles:
  - name: post1
    p: (x - 350001.3 - c1)**2 + (y - 5200000)**2 - 0.2**2
  - name: post2
    p: (x - 350002.6)**2 + (y - 5200000.05)**2 - 0.2**2
goal: {p: (x - 350004)**2 + (y - 5200000)**2 - 0.25**2, risk: 0.05}
cost: {stage: ax**2 + ay**2}
