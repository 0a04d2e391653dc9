# Experiment 2 of Han, Jasour and Williams (ICRA 2022): an aerial vehicle in 3D with wind
# on every control, an uncertain start and six moving balls of uncertain radius and position.
#
# The paper gives neither the balls' trajectories nor the goal radius. The choice here:
# each ball moves on a straight line, centre(t) = c0 + vel*t, plus a Gaussian offset of
# variance 0.001 per axis (std 0.0316), drawn once; radius uniform on [0.2, 0.4].
# The straight path from the start (-1, -1, -1) to the goal (1, 1, 1) at constant speed is
# at (-1 + 2t, -1 + 2t, -1 + 2t): ball1 sits on it at t = 0.3 and ball2 at t = 0.7, so the
# planner must go around both. The goal is the ball of radius 0.3 around (1, 1, 1).
name: aerial-vehicle
horizon: {steps: 10, dt: 0.1}
states: [x, y, z]
controls:
  v: {low: 0}                 # speed
  theta: {}                   # polar angle (from the z axis)
  phi: {}                     # azimuth
noise:
  wv: {dist: uniform, low: -0.1, high: 0.1}
  wth: {dist: uniform, low: -0.1, high: 0.1}
  wph: {dist: uniform, low: -0.1, high: 0.1}
dynamics:
  x: x + dt*(v + wv)*sin(theta + wth)*cos(phi + wph)
  y: y + dt*(v + wv)*sin(theta + wth)*sin(phi + wph)
  z: z + dt*(v + wv)*cos(theta + wth)
initial:
  x: {dist: uniform, low: -1.05, high: -0.95}
  y: {dist: uniform, low: -1.05, high: -0.95}
  z: {dist: uniform, low: -1.05, high: -0.95}
parameters:
  r1: {dist: uniform, low: 0.2, high: 0.4}
  o1x: {dist: normal, mean: 0, std: 0.0316}
  o1y: {dist: normal, mean: 0, std: 0.0316}
  o1z: {dist: normal, mean: 0, std: 0.0316}
  r2: {dist: uniform, low: 0.2, high: 0.4}
  o2x: {dist: normal, mean: 0, std: 0.0316}
  o2y: {dist: normal, mean: 0, std: 0.0316}
  o2z: {dist: normal, mean: 0, std: 0.0316}
  r3: {dist: uniform, low: 0.2, high: 0.4}
  o3x: {dist: normal, mean: 0, std: 0.0316}
  o3y: {dist: normal, mean: 0, std: 0.0316}
  o3z: {dist: normal, mean: 0, std: 0.0316}
  r4: {dist: uniform, low: 0.2, high: 0.4}
  o4x: {dist: normal, mean: 0, std: 0.0316}
  o4y: {dist: normal, mean: 0, std: 0.0316}
  o4z: {dist: normal, mean: 0, std: 0.0316}
  r5: {dist: uniform, low: 0.2, high: 0.4}
  o5x: {dist: normal, mean: 0, std: 0.0316}
  o5y: {dist: normal, mean: 0, std: 0.0316}
  o5z: {dist: normal, mean: 0, std: 0.0316}
  r6: {dist: uniform, low: 0.2, high: 0.4}
  o6x: {dist: normal, mean: 0, std: 0.0316}
  o6y: {dist: normal, mean: 0, std: 0.0316}
  o6z: {dist: normal, mean: 0, std: 0.0316}
risk: 0.1                     # per ball and step
bound: vp
obstacles:
  - name: ball1            # on the straight line at t = 0.3 (centre (-0.4, -0.4, -0.4))
    p: (x - (-0.55 + 0.5*t) - o1x)**2 + (y - (-0.4) - o1y)**2 + (z - (-0.4) - o1z)**2 - r1**2
  - name: ball2            # on the straight line at t = 0.7 (centre (0.4, 0.4, 0.4))
    p: (x - (0.4) - o2x)**2 + (y - (0.75 - 0.5*t) - o2y)**2 + (z - (0.4) - o2z)**2 - r2**2
  - name: ball3            # sweeps up through the region below the line
    p: (x - (0.5) - o3x)**2 + (y - (-0.6 + 0.5*t) - o3y)**2 + (z - (0 + 0.3*t) - o3z)**2 - r3**2
  - name: ball4            # drifts toward the line from the side
    p: (x - (-0.6 + 0.3*t) - o4x)**2 + (y - (0.5 - 0.3*t) - o4y)**2 + (z - (0.3) - o4z)**2 - r4**2
  - name: ball5            # descends from above
    p: (x - (0.1) - o5x)**2 + (y - (-0.1) - o5y)**2 + (z - (0.9 - 0.6*t) - o5z)**2 - r5**2
  - name: ball6            # rises near the goal
    p: (x - (0.9 - 0.2*t) - o6x)**2 + (y - (0.3 + 0.2*t) - o6y)**2 + (z - (-0.5 + 0.2*t) - o6z)**2 - r6**2
goal:
  p: (x - 1)**2 + (y - 1)**2 + (z - 1)**2 - 0.3**2
  risk: 0.1                   # reach the goal with probability >= 0.9
cost:
  stage: v**2 + theta**2 + phi**2
