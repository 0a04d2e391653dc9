# Experiment 1 of Han, Jasour and Williams (ICRA 2022), exactly as written: an underwater
# vehicle with uncertain start, disturbed speed and heading, four uncertain obstacles and a
# goal of radius 0.1. The paper's cost sums v^2 + theta^2 over the controls; there are no
# control bounds.
#
# This problem cannot be solved, and riskplan says so (exit 3). The final position is
# x_T = x_0 + D with D independent of x_0, and x_0 is uniform on [-0.1, 0.1]^2 (area 0.04),
# so P(x_T in a disk of radius 0.1) <= pi*0.1^2 / 0.04 = pi/4 = 0.785 < 0.9 for every
# open-loop plan. The moment bound cannot certify a goal risk below about 0.75 either.
# See underwater_feasible.yaml for the variant that can be solved.
name: underwater-vehicle
horizon: {steps: 10, dt: 0.1}
states: [x, y]
controls:
  v: {}
  theta: {}
noise:
  wv: {dist: uniform, low: -0.1, high: 0.1}
  wth: {dist: uniform, low: -0.1, high: 0.1}
dynamics:
  x: x + dt*(v + wv)*cos(theta + wth)
  y: y + dt*(v + wv)*sin(theta + wth)
initial:
  x: {dist: uniform, low: -0.1, high: 0.1}
  y: {dist: uniform, low: -0.1, high: 0.1}
parameters:
  w1: {dist: beta, a: 9, b: 0.5}
  w2: {dist: uniform, low: -0.02, high: 0.02}
  w3: {dist: uniform, low: -0.02, high: 0.02}
  w4: {dist: uniform, low: -0.02, high: 0.02}
risk: 0.1
bound: vp
obstacles:
  - name: blob        # the degree-5 obstacle; its unsafe set has two regions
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
  p: (x - 0.5)**2 + (y - 1)**2 - 0.1**2
  risk: 0.1
cost:
  stage: v**2 + theta**2
