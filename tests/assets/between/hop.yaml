# A point that steps over a post: two steps of 1 s, each certified, the straight segment
# between the start and step 1 through the post (riskplan warns of it).
name: hop
horizon: {steps: 2, dt: 1.0}
states: [x, y]
controls:
  vx: {}
  vy: {}
noise:
  w: {dist: normal, mean: 0, std: 0.01}
dynamics:
  x: x + dt*(vx + w)
  y: y + dt*vy
initial:
  x: {dist: normal, mean: 0, std: 0.01}
  y: {dist: normal, mean: 0, std: 0.01}
risk: 0.05
obstacles:
  - name: post
    p: (x - 0.5)**2 + y**2 - 0.2**2
goal: {p: (x - 2)**2 + y**2 - 0.2**2, risk: 0.1}
cost: {stage: vx**2 + vy**2}
