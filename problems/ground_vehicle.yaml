# Experiment 3 of Han, Jasour and Williams (ICRA 2022): a ground vehicle with uncertain
# start, noisy acceleration and steering, and two moving vehicles with uncertain positions.
#
# theta is a state inside cos/sin and multiplies the state v, so the moment system carries
# mixed moments E[x^a y^b v^c cos^d(theta) sin^e(theta) theta^f], found by closure.
#
# The paper does not give the goal. Here it is the disk of radius 0.5 around (0.3, 1.6):
# the vehicle starts at the origin heading pi/3 and must cross the lane y = 1, along which
# the first vehicle drives from x = 0 to x = 1 during the horizon (t = k*dt).
name: ground-vehicle
horizon: {steps: 10, dt: 0.1}
states: [x, y, v, theta]
controls:
  a: {}                       # acceleration
  u: {}                       # steering rate
noise:
  wv: {dist: normal, mean: 0, std: 1}        # variance 1
  wth: {dist: beta, a: 1, b: 3}              # on [0, 1]
dynamics:
  x: x + dt*v*cos(theta)
  y: y + dt*v*sin(theta)
  v: v + dt*(a + wv)
  theta: theta + dt*(u + wth)
initial:
  x: {dist: uniform, low: -0.05, high: 0.05}
  y: {dist: uniform, low: -0.05, high: 0.05}
  v: {dist: uniform, low: 0, high: 0.1}
  theta: {dist: uniform, low: pi/3 - 0.1, high: pi/3 + 0.1}
parameters:
  w1: {dist: uniform, low: -0.1, high: 0.1}
  w2: {dist: uniform, low: -0.05, high: 0.05}
risk: 0.1
bound: vp
obstacles:
  - name: vehicle1            # drives right along y = 1
    p: (x - (w1 + t))**2 + (y - 1)**2 - 0.2**2
  - name: vehicle2            # drives right along y = -0.5
    p: (x - (1 + w2 + t))**2 + (y + 0.5)**2 - 0.2**2
goal:
  p: (x - 0.3)**2 + (y - 1.6)**2 - 0.5**2
  risk: 0.1
cost:
  stage: a**2 + u**2
