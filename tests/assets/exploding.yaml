# Valid but numerically hopeless: the state grows by a factor 40 every step, so the moments
# overflow to Inf within the horizon.
name: exploding
horizon: {steps: 200, dt: 0.1}
states: [x]
controls: {u: {}}
noise: {w: {dist: normal, mean: 0, std: 1}}
dynamics: {x: 40*x + u + w}
initial: {x: {dist: uniform, low: 1, high: 2}}
risk: 0.1
goal: {p: x**2 - 1}
cost: {stage: u**2}
