# Experiment 1 of Han, Jasour and Williams (ICRA 2022), made solvable: the same vehicle,
# disturbances, obstacles, risks and cost as underwater.yaml, with two changes.
#
# 1. Goal radius 0.3 instead of 0.1. With x_0 uniform on [-0.1, 0.1]^2 and x_T = x_0 + D
#    (D independent of x_0), no open-loop plan reaches a disk of radius 0.1 with probability
#    above pi/4 = 0.785, so the paper's goal risk of 0.1 cannot be met; a radius-0.3 disk can
#    be reached with probability >= 0.9 and the moment bound can certify it.
# 2. v >= 0. Without a bound, the plan may drive backwards (negative v with the heading
#    turned by pi), which gives the same path at the same cost: a needless ambiguity.
name: underwater-vehicle-feasible
horizon: {steps: 10, dt: 0.1}
states: [x, y]
controls:
  v: {low: 0}
  theta: {}
noise:                        # fresh draw at every step
  wv: {dist: uniform, low: -0.1, high: 0.1}
  wth: {dist: uniform, low: -0.1, high: 0.1}
dynamics:
  x: x + dt*(v + wv)*cos(theta + wth)
  y: y + dt*(v + wv)*sin(theta + wth)
initial:
  x: {dist: uniform, low: -0.1, high: 0.1}
  y: {dist: uniform, low: -0.1, high: 0.1}
parameters:                   # drawn once per run
  w1: {dist: beta, a: 9, b: 0.5}
  w2: {dist: uniform, low: -0.02, high: 0.02}
  w3: {dist: uniform, low: -0.02, high: 0.02}
  w4: {dist: uniform, low: -0.02, high: 0.02}
risk: 0.1                     # per obstacle and step
bound: vp
obstacles:
  - name: blob                # the degree-5 obstacle; its unsafe set has two regions
    p: >-
      0.42*x**5 + 1.18*x**4*y + 0.47*x**4 - 0.3*x**3*y**2 + 0.57*x**3*y - 0.6*x**3
      + 0.65*x**2*y**3 - 0.17*x**2*y**2 - 1.87*x**2*y - 0.06*x**2 - 0.69*x*y**4
      + 0.14*x*y**3 + 0.85*x*y**2 - 0.6*x*y + 0.21*x - 0.01*y**5 + 0.06*y**4
      + 0.07*y**3 + 0.41*y**2 + 0.08*y - 0.07 + 0.1*w1
  - name: disk2
    p: (x - 0.4)**2 + (y + 0.5 + w2)**2 - 0.3**2
  - name: disk3
    p: x**2 + (y + 1.0 + w3)**2 - 0.3**2
  - name: disk4
    p: (x + 0.7)**2 + (y + 0.5 + w4)**2 - 0.2**2
goal:
  p: (x - 0.5)**2 + (y - 1)**2 - 0.3**2
  risk: 0.1                   # reach the goal with probability >= 0.9
cost:
  stage: v**2 + theta**2
