"""Where the plan's mean path crosses an obstacle between two steps.

The chance constraints hold at the steps k = 1..T (the paper's discrete-time problem):
nothing is said of the robot between them, and a plan with fast controls can step over an
obstacle, certified at every step. This check names such crossings so that the user can
refine the horizon: the mean states of consecutive steps joined by a straight segment
(time interpolated too, for moving obstacles), each obstacle at its parameters' means, and
a crossing where the segment dips into the obstacle although both ends are outside.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from riskplan.spec.expressions import evaluate

#: points along each segment (its ends included)
POINTS = 33


def crossings(problem: Any, system: Any, controls: np.ndarray) -> list[tuple[str, int]]:
    """(obstacle, k) for every obstacle whose mean path enters it between steps k and k + 1
    while outside at both."""
    with np.errstate(all="ignore"):
        means, _ = system.state_statistics(system.propagate(controls))
    if not np.all(np.isfinite(means)):
        return []
    T = problem.steps
    s = np.linspace(0.0, 1.0, POINTS)
    env: dict[str, Any] = {"dt": problem.dt}
    for j, name in enumerate(problem.states):
        env[name] = (means[:-1, j, None] * (1.0 - s) + means[1:, j, None] * s).ravel()
    steps = (np.arange(T)[:, None] + s).ravel()
    env.update(t=steps * problem.dt, k=steps)
    env.update({name: float(d.mean) for name, d in problem.parameters.items()})
    found = []
    for obstacle in problem.obstacles:
        with np.errstate(all="ignore"):
            values = np.broadcast_to(evaluate(obstacle.p.tree, env, np.sin, np.cos), steps.shape).reshape(T, POINTS)
        outside = (values[:, 0] > 0) & (values[:, -1] > 0)
        for k in np.flatnonzero(outside & np.any(values[:, 1:-1] <= 0, axis=1)).tolist():
            found.append((obstacle.name, int(k)))
    return found


def crossing_warnings(problem: Any, system: Any, controls: np.ndarray) -> list[str]:
    """One warning per obstacle the mean path crosses between steps."""
    by_obstacle: dict[str, list[int]] = {}
    for name, k in crossings(problem, system, controls):
        by_obstacle.setdefault(name, []).append(k)
    out = []
    for name, ks in by_obstacle.items():
        where = ", ".join(f"{k} and {k + 1}" for k in ks[:3]) + (f" (and {len(ks) - 3} more)" if len(ks) > 3 else "")
        out.append(f"the mean path crosses obstacle '{name}' between steps {where}: the chance constraints "
                   "hold at the steps only; more steps (a smaller dt) or bounds on the controls keep the path "
                   "out between them")
    return out
