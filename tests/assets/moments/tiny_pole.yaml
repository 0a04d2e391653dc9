# A point 8 km / 3 km out past a pole of uniform radius at risk 1e-5, the goal at 1e-3
# (order auto: 8). One start stops (Error_In_Step_Computation) at a plan the bound
# certifies; solved once more from it, IPOPT converges to a plan 0.3% cheaper that misses the
# pole's risk by its error estimate (1.001e-5).
name: tiny-pole
horizon: {steps: 15, dt: 0.2}
states: [x, y]
controls:
  vx: {low: -2, high: 2}
  vy: {low: -2, high: 2}
noise:
  wx: {dist: normal, mean: 0, std: 0.01}
  wy: {dist: uniform, low: -0.02, high: 0.02}
dynamics:
  x: x + dt*vx + wx
  y: y + dt*vy + wy
initial:
  x: {dist: normal, mean: 8000, std: 0.01}
  y: {dist: normal, mean: -3000, std: 0.01}
parameters:
  r: {dist: uniform, low: 0.25, high: 0.3}
risk: 0.00001
obstacles:
  - name: pole
    p: (x - 8001.5)**2 + (y + 3000)**2 - r**2
goal: {p: (x - 8003)**2 + (y + 3000)**2 - 0.2**2, risk: 0.001}
cost: {stage: vx**2 + vy**2}
