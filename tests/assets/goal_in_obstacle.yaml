# Valid but infeasible: the goal lies inside an obstacle that is there at every step.
name: goal-in-obstacle
horizon: {steps: 8, dt: 0.1}
states: [x, y]
controls: {vx: {}, vy: {}}
noise: {w: {dist: uniform, low: -0.05, high: 0.05}}
dynamics:
  x: x + dt*vx + dt*w
  y: y + dt*vy
initial:
  x: {dist: uniform, low: -0.05, high: 0.05}
  y: {dist: uniform, low: -0.05, high: 0.05}
risk: 0.1
# VP's bound needs E[p]/sqrt(E[p^2]) above a kappa, so a search on that ratio can prove that
# no plan is certified; the moments bound needs no such ratio and proves nothing of the kind
bound: vp
obstacles:
  - {name: wall, p: (x - 1)**2 + (y - 1)**2 - 0.5**2}
goal: {p: (x - 1)**2 + (y - 1)**2 - 0.3**2}
cost: {stage: vx**2 + vy**2}
