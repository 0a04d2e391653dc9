# A double integrator in 3D, 120 m out, past a ball of uncertain radius on the straight line,
# Laplace, normal and uniform noise on the three axes: four ways round (two pairs of mirror images).
name: integrator3d-ball
horizon: {steps: 16, dt: 0.15}
states: [x, y, z, vx, vy, vz]
controls:
  ax: {low: -5, high: 5}
  ay: {low: -5, high: 5}
  az: {low: -5, high: 5}
noise:
  wx: {dist: laplace, loc: 0, scale: 0.05}
  wy: {dist: normal, mean: 0, std: 0.05}
  wz: {dist: uniform, low: -0.1, high: 0.1}
dynamics:
  x: x + dt*vx
  y: y + dt*vy
  z: z + dt*vz
  vx: vx + dt*(ax + wx)
  vy: vy + dt*(ay + wy)
  vz: vz + dt*(az + wz)
initial:
  x: {dist: normal, mean: 120, std: 0.01}
  y: {dist: normal, mean: -40, std: 0.01}
  z: {dist: normal, mean: 10, std: 0.01}
  vx: {dist: constant, value: 0}
  vy: {dist: constant, value: 0}
  vz: {dist: constant, value: 0}
parameters:
  r: {dist: uniform, low: 0.2, high: 0.3}
risk: 0.01
obstacles:
  - name: ball
    p: (x - 121)**2 + (y + 40)**2 + (z - 10)**2 - r**2
goal: {p: (x - 122.5)**2 + (y + 40)**2 + (z - 10)**2 - 0.25**2, risk: 0.05}
cost: {stage: ax**2 + ay**2 + az**2}
