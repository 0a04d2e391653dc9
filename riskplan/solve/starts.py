"""Starting points for the main solve, chosen to differ in homotopy.

A plan that must pass an obstacle has a way round each side, and the straight path through
a symmetric obstacle is a saddle of the chance constraint: IPOPT started there may never
leave it. So where the deterministic twin of the phase-1 start crosses an obstacle (its
polynomial at the parameters' means is <= 0 somewhere), the twin is steered past each side
of it (in a plane, left and right of the path; in 3D, four directions around it), for every
combination of sides over the crossed obstacles (at most ``MAX_HOMOTOPY`` in a plane,
``MAX_AROUND`` in 3D, the whole path past the same side first). Further starts
are random: controls drawn within their bounds, or about the twin's controls at their own
scale where a control is unbounded. Start ``i`` depends only on the problem, ``i`` and the
seed, so asking for more starts never changes the first ones.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from riskplan.compile.centre import nominal_trajectory
from riskplan.compile.model import CompiledSystem
from riskplan.nlp.nominal import Waypoint, nominal_program
from riskplan.solve.ipopt import make_solver, run_solver
from riskplan.solve.search import clip_to_bounds, wrap_periodic
from riskplan.spec.expressions import evaluate, symbols

MAX_HOMOTOPY = 8
MAX_AROUND = 4
#: IPOPT iterations for steering the twin: a start need not be optimal, only on its side
STEER_ITERATIONS = 50
#: up to this many steps the twin is steered with exact Hessians: 5-21 IPOPT iterations to
#: its optimum, where L-BFGS stopped at the 50-iteration limit (aerial: 0.13 s per start
#: against 0.03 s with building); the Hessian of the twin, nested T deep, costs superlinear
#: time to build (a unicycle: 0.05 s at T = 24, 0.28 s at 40, 1.2 s at 80, 12.7 s at 160)
STEER_EXACT_STEPS = 32
#: how far past the obstacle's edge (in units of the distance from the crossing to the edge)
#: the steered twin is pulled
CLEARANCE = 1.5


@dataclass
class Start:
    """A starting point: its controls, or the waypoints its controls are steered through
    (made by :func:`realized`, in the process that solves from it)."""

    label: str
    controls: np.ndarray | None = None
    waypoints: tuple[Waypoint, ...] = ()


@dataclass
class Crossing:
    """Where the twin's path runs through an obstacle: the deepest step, the states the
    obstacle depends on, and the directions (unit vectors in those states) to pass it by."""

    obstacle: str
    step: int
    states: tuple[str, ...]
    point: np.ndarray
    sides: list[tuple[str, np.ndarray, float]]  # (label, direction, distance to the edge)


def starting_points(system: CompiledSystem, guess: np.ndarray, count: int | None, seed: int,
                    verbose: bool = False) -> list[Start]:
    """``count`` starts (None: one per way round the crossed obstacles, or just ``guess``
    when the twin crosses none)."""
    homotopy = homotopy_starts(system, guess, verbose)
    first = homotopy or [Start("phase 1", np.asarray(guess, dtype=float))]
    wanted = len(first) if count is None else count
    points = first[:wanted]
    for r in range(wanted - len(points)):
        points.append(Start(f"random {r + 1}", random_controls(system, guess, seed, r)))
    return points


def crossings(system: CompiledSystem, controls: np.ndarray) -> list[Crossing]:
    """The obstacles the deterministic twin of ``controls`` runs through."""
    path = nominal_trajectory(system, controls)
    if not np.all(np.isfinite(path)):
        return []
    out = []
    for c in system.constraints:
        if c.kind != "obstacle":
            continue
        names = tuple(s for s in system.states if s in symbols(c.tree))
        if not names:
            continue
        values = np.array([_obstacle_at(system, c.tree, path[k], k) for k in range(1, system.steps + 1)])
        if not np.all(np.isfinite(values)) or values.min() > 0:
            continue
        k = int(np.argmin(values)) + 1
        cols = [system.states.index(s) for s in names]
        point = path[k, cols]
        heading = path[min(k + 1, system.steps), cols] - path[max(k - 1, 0), cols]
        if np.linalg.norm(heading) < 1e-12:
            heading = path[-1, cols] - path[0, cols]
        sides = []
        for label, direction in _around(heading):
            distance = _edge_distance(system, c.tree, path[k], cols, direction, k)
            if distance is not None:
                sides.append((label, direction, distance))
        if sides:
            out.append(Crossing(c.name, k, names, point, sides))
    return out


def realized(system: CompiledSystem, guess: np.ndarray, start: Start, verbose: bool = False) -> Start:
    """``start`` with its controls: the twin of ``guess`` steered through its waypoints."""
    if start.controls is not None:
        return start
    return Start(start.label, _steered(system, guess, list(start.waypoints), verbose), start.waypoints)


def homotopy_starts(system: CompiledSystem, guess: np.ndarray, verbose: bool = False) -> list[Start]:
    """Every combination of sides of the obstacles the twin crosses, as waypoints (the
    controls are steered when the start is solved)."""
    crossed = crossings(system, guess)
    if not crossed:
        return []
    out = []
    combos = _combinations([len(c.sides) for c in crossed])
    for combo in combos:
        waypoints, labels = [], []
        for crossing, side in zip(crossed, combo):
            label, direction, distance = crossing.sides[side]
            target = crossing.point + CLEARANCE * distance * direction
            waypoints.append(Waypoint(crossing.step, crossing.states, tuple(float(v) for v in target),
                                      float(distance)))
            labels.append(f"{crossing.obstacle} {label}")
        out.append(Start(", ".join(labels), waypoints=tuple(waypoints)))
    return out


def _combinations(sides: list[int]) -> list[tuple[int, ...]]:
    """Side indices per crossed obstacle: first the whole path past the same side of every
    obstacle, then the mixed combinations, in order; at most MAX_HOMOTOPY in a plane and
    MAX_AROUND where an obstacle is passed in more than two directions (in 3D a ball
    separates no ways round, so a few directions suffice to leave the saddle)."""
    cap = MAX_HOMOTOPY if max(sides) <= 2 else MAX_AROUND
    same = [tuple([j] * len(sides)) for j in range(min(sides))]
    rest = [c for c in itertools.product(*[range(n) for n in sides]) if c not in same]
    return (same + rest)[:cap]


def random_controls(system: CompiledSystem, guess: np.ndarray, seed: int, index: int) -> np.ndarray:
    """Random start ``index``: a bounded control uniform within its bounds at each step,
    an unbounded one the twin's control plus normal noise at a quarter of its own scale
    (its largest magnitude, or its range over the horizon if that is larger; 0.1 if it is 0)."""
    rng = np.random.default_rng([seed, index])
    out = np.array(guess, dtype=float, copy=True)
    for i, c in enumerate(system.controls):
        column = out[:, i]
        if c["low"] is not None and c["high"] is not None:
            out[:, i] = rng.uniform(c["low"], c["high"], len(column))
        else:
            scale = max(float(np.max(np.abs(column))), float(np.ptp(column)), 0.0) or 0.1
            out[:, i] = column + 0.25 * scale * rng.normal(0.0, 1.0, len(column))
    return clip_to_bounds(system, out)


# --- geometry ------------------------------------------------------------------------------


def _obstacle_at(system: CompiledSystem, tree, state: np.ndarray, k: int) -> float:
    env = {"t": k * system.dt, "k": float(k), "dt": system.dt, **system.nominal["parameters"],
           **dict(zip(system.states, state.tolist()))}
    with np.errstate(all="ignore"):
        return float(evaluate(tree, env, np.sin, np.cos))


def _around(heading: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Unit directions across the path: in a plane, left and right of it; in more
    dimensions, +- two directions orthogonal to it (four ways round); none on a line."""
    n = len(heading)
    if n < 2:
        return []
    unit = heading / np.linalg.norm(heading)
    if n == 2:
        left = np.array([-unit[1], unit[0]])
        return [("left", left), ("right", -left)]
    # an orthonormal basis of the complement, ordered deterministically (QR of [unit, I])
    q, _ = np.linalg.qr(np.column_stack([unit, np.eye(n)]))
    a, b = q[:, 1], q[:, 2]
    a, b = a * _sign(a), b * _sign(b)
    return [("side a+", a), ("side a-", -a), ("side b+", b), ("side b-", -b)]


def _sign(v: np.ndarray) -> float:
    j = int(np.argmax(np.abs(v)))
    return 1.0 if v[j] >= 0 else -1.0


def _edge_distance(system: CompiledSystem, tree, state: np.ndarray, cols: list[int], direction: np.ndarray,
                   k: int) -> float | None:
    """How far from ``state`` along ``direction`` the obstacle (at the parameters' means)
    ends: doubling, then bisection."""
    def value(t: float) -> float:
        moved = state.copy()
        moved[cols] = state[cols] + t * direction
        return _obstacle_at(system, tree, moved, k)

    span = float(np.max(np.abs(state[cols]))) if len(cols) else 1.0
    t = 1e-3 * max(span, 1.0)
    inside = 0.0
    for _ in range(60):
        if value(t) > 0:
            break
        inside, t = t, 2 * t
    else:
        return None  # the obstacle does not end in this direction
    low, high = inside, t
    for _ in range(40):
        mid = 0.5 * (low + high)
        low, high = (low, mid) if value(mid) > 0 else (mid, high)
    return high if math.isfinite(high) and high > 0 else None


def _steered(system: CompiledSystem, guess: np.ndarray, waypoints: list[Waypoint], verbose: bool) -> np.ndarray:
    """Controls whose twin passes the waypoints and still heads for the goal."""
    program = nominal_program(system, guess, waypoints=waypoints)
    hessian = "exact" if system.steps <= STEER_EXACT_STEPS else None
    solver, _ = make_solver(program, verbose, max_iter=STEER_ITERATIONS, hessian=hessian)
    controls = run_solver(solver, program, program.x0).controls
    if not np.all(np.isfinite(controls)):
        return guess
    return wrap_periodic(system, clip_to_bounds(system, controls))
