# A quadrotor-like point 10 m up through a balloon whose x is bimodal (beta 0.4, 0.4), a
# skewed (gamma) vertical gust, a mission risk of 0.001 and the goal at 0.01: order auto
# takes four moments of q, which certify no plan; six do.
name: drone-balloon
horizon: {steps: 20, dt: 0.2}
states: [x, y, z]
controls:
  ux: {low: -2, high: 2}
  uy: {low: -2, high: 2}
  uz: {low: -2, high: 2}
noise:
  wx: {dist: normal, mean: 0, std: 0.01}
  wy: {dist: normal, mean: 0, std: 0.01}
  wz: {dist: gamma, shape: 2, scale: 0.005, loc: -0.01}
dynamics:
  x: x + dt*ux + wx
  y: y + dt*uy + wy
  z: z + dt*uz + wz
initial:
  x: {dist: normal, mean: 0, std: 0.02}
  y: {dist: normal, mean: 0, std: 0.02}
  z: {dist: normal, mean: 10, std: 0.02}
parameters:
  bx: {dist: beta, a: 0.4, b: 0.4, low: -0.3, high: 0.3}
mission_risk: 0.001
obstacles:
  - name: balloon
    p: (x - 2 - bx)**2 + y**2 + (z - 10)**2 - 0.4**2
goal: {p: (x - 4)**2 + y**2 + (z - 10)**2 - 0.3**2, risk: 0.01}
cost: {stage: ux**2 + uy**2 + uz**2}
