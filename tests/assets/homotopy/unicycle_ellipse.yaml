# A unicycle drives from (0, 0) to (2, 0) around an ellipse centred on the straight line:
# symmetric, so the straight-line guess sits on a saddle; the two ways round cost the same.
name: unicycle-ellipse
horizon: {steps: 20, dt: 0.15}
states: [x, y, theta]
controls:
  v: {low: 0, high: 2, guess: 0.7}
  omega: {low: -2, high: 2}
noise:
  wv: {dist: normal, mean: 0, std: 0.1}
  wom: {dist: normal, mean: 0, std: 0.1}
dynamics:
  x: x + dt*(v + wv)*cos(theta)
  y: y + dt*(v + wv)*sin(theta)
  theta: theta + dt*(omega + wom)
initial:
  x: {dist: normal, mean: 0, std: 0.02}
  y: {dist: normal, mean: 0, std: 0.02}
  theta: {dist: normal, mean: 0, std: 0.02}
parameters:
  cx: {dist: normal, mean: 0, std: 0.03}
  cy: {dist: normal, mean: 0, std: 0.03}
risk: 0.05
obstacles:
  - name: ellipse
    p: (x - 1 - cx)**2/0.3**2 + (y - cy)**2/0.2**2 - 1
goal: {p: (x - 2)**2 + y**2 - 0.3**2, risk: 0.1}
cost: {stage: v**2 + 0.5*omega**2}
