# A point in 3D (velocity controlled) with a ball centred on the straight line to the goal.
name: point3d-ball
horizon: {steps: 15, dt: 0.1}
states: [x, y, z]
controls:
  vx: {low: -3, high: 3}
  vy: {low: -3, high: 3}
  vz: {low: -3, high: 3}
noise:
  wx: {dist: laplace, loc: 0, scale: 0.03}
  wy: {dist: laplace, loc: 0, scale: 0.03}
  wz: {dist: laplace, loc: 0, scale: 0.03}
dynamics:
  x: x + dt*(vx + wx)
  y: y + dt*(vy + wy)
  z: z + dt*(vz + wz)
initial:
  x: {dist: normal, mean: 0, std: 0.01}
  y: {dist: normal, mean: 0, std: 0.01}
  z: {dist: normal, mean: 0, std: 0.01}
parameters:
  r: {dist: uniform, low: 0.28, high: 0.32}
risk: 0.05
obstacles:
  - name: ball
    p: (x - 1)**2 + y**2 + z**2 - r**2
goal: {p: (x - 2)**2 + y**2 + z**2 - 0.2**2, risk: 0.1}
cost: {stage: vx**2 + vy**2 + vz**2}
