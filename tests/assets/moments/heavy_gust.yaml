# A point robot crosses 2 m past a post on the straight path under heavy-tailed gusts
# (Student t with 9 degrees of freedom: its moments of order 9 and above are infinite).
name: heavy-gust
horizon: {steps: 10, dt: 0.2}
states: [x, y]
controls:
  vx: {low: -3, high: 3, guess: 1}
  vy: {low: -3, high: 3}
noise:
  gx: {dist: student_t, df: 9, scale: 0.015}
  gy: {dist: student_t, df: 9, scale: 0.015}
dynamics:
  x: x + dt*vx + 0.2*gx
  y: y + dt*vy + 0.2*gy
initial:
  x: {dist: normal, mean: 0, std: 0.01}
  y: {dist: normal, mean: 0, std: 0.01}
risk: 0.001
obstacles:
  - name: post
    p: (x - 1)**2 + y**2 - 0.15**2
goal: {p: (x - 2)**2 + y**2 - 0.2**2, risk: 0.05}
cost: {stage: vx**2 + vy**2}
