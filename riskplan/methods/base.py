"""What the baseline planners share: the problem's expressions as CasADi functions, the
program each baseline builds, and the per-step risks they impose (their solve, from the
moment planner's starting points, is :mod:`riskplan.methods.planner`).

A baseline plans with its own model of the uncertainty (a Gaussian approximation, or
samples) instead of the exact moments, so nothing it returns is certified for the true
system: its status says only whether its own constraints hold at the plan it found.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from riskplan.spec.expressions import evaluate, evaluate_all
from riskplan.spec.problem import Problem

#: a constraint row holds when violated by at most this (relative to its scale)
FEASIBILITY_TOLERANCE = 1e-6


@dataclass
class Symbols:
    """The problem's states, parameters, controls and noise as CasADi SX symbols, and its
    dynamics, obstacles, goal and cost as expressions in them (``t``, ``k``, ``dt`` are
    symbols too, so one expression serves every step)."""

    problem: Problem
    x: ca.SX = field(init=False)
    theta: ca.SX = field(init=False)
    u: ca.SX = field(init=False)
    w: ca.SX = field(init=False)
    t: ca.SX = field(init=False)
    k: ca.SX = field(init=False)

    def __post_init__(self) -> None:
        p = self.problem
        self.x = ca.SX.sym("x", len(p.states))
        self.theta = ca.SX.sym("theta", len(p.parameters))
        self.u = ca.SX.sym("u", len(p.controls))
        self.w = ca.SX.sym("w", len(p.noise))
        self.t = ca.SX.sym("t")
        self.k = ca.SX.sym("k")

    @property
    def env(self) -> dict[str, Any]:
        p = self.problem
        env: dict[str, Any] = {"t": self.t, "k": self.k, "dt": p.dt}
        env.update({s: self.x[i] for i, s in enumerate(p.states)})
        env.update({n: self.theta[i] for i, n in enumerate(p.parameters)})
        env.update({c.name: self.u[i] for i, c in enumerate(p.controls)})
        env.update({n: self.w[i] for i, n in enumerate(p.noise)})
        return env

    def dynamics(self) -> ca.Function:
        """x_{k+1} = f(x, u, w, t, k)."""
        p = self.problem
        f = ca.vertcat(*evaluate_all([p.dynamics[s].tree for s in p.states], self.env, ca.sin, ca.cos))
        return ca.Function("f", [self.x, self.u, self.w, self.t, self.k], [f])

    def constraint(self, tree: Any) -> ca.Function:
        """An obstacle's or the goal's polynomial q(x, theta, t, k)."""
        q = evaluate(tree, self.env, ca.sin, ca.cos)
        return ca.Function("q", [self.x, self.theta, self.t, self.k], [ca.SX(q) if not isinstance(q, ca.SX) else q])

    def cost(self, tree: Any | None) -> ca.Function | None:
        """A stage (or terminal) cost c(x, u, t, k); None when the file has none."""
        if tree is None:
            return None
        c = evaluate(tree, self.env, ca.sin, ca.cos)
        return ca.Function("c", [self.x, self.u, self.t, self.k], [c if isinstance(c, ca.SX) else ca.SX(c)])


@dataclass
class BaselineProgram:
    """An NLP over the controls (k-major, as the moment planner's) and the baseline's own
    variables after them. ``rows`` are the chance-constraint surrogates, each >= 0 when it
    holds (with ``scales`` to judge a violation by); ``estimate`` maps a solution vector to
    the baseline's own risk estimates (``obstacles``: name -> T numbers, ``goal``)."""

    x: Any        # ca.SX or ca.MX
    f: Any
    g: Any
    lbg: np.ndarray
    ubg: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    n_controls: int
    steps: int
    extra_start: Callable[[np.ndarray], np.ndarray]
    estimate: Callable[[np.ndarray], dict[str, Any]]
    scale: Callable[[np.ndarray], np.ndarray]   # each row's natural size at a point
    notes: list[str] = field(default_factory=list)

    def controls_of(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x[: self.steps * self.n_controls], dtype=float).reshape(self.steps, self.n_controls)

    def x0(self, controls: np.ndarray) -> np.ndarray:
        u = np.asarray(controls, dtype=float).ravel()
        return np.concatenate([u, self.extra_start(u)])

    def violation(self, x: np.ndarray, start: np.ndarray) -> float:
        """The largest violation of a row or variable bound, relative to the row's size at
        ``start`` and at ``x``."""
        g = np.asarray(ca.Function("g", [self.x], [self.g])(x), dtype=float).ravel()
        scale = np.maximum(np.maximum(self.scale(start), self.scale(x)), 1e-12)
        with np.errstate(invalid="ignore"):
            over = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0) / scale
        bounds = np.maximum(np.maximum(self.lbx - x, x - self.ubx), 0.0)
        worst = max(float(np.max(over, initial=0.0)), float(np.max(bounds, initial=0.0)))
        return worst if np.all(np.isfinite(g)) else float("inf")


def control_bounds(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    lo = np.array([-np.inf if c.low is None else c.low for c in problem.controls])
    hi = np.array([np.inf if c.high is None else c.high for c in problem.controls])
    return np.tile(lo, problem.steps), np.tile(hi, problem.steps)


def per_step_risks(problem: Problem) -> dict[str, float]:
    """Each obstacle's risk at every step. With ``mission_risk``, the baselines split the
    mission's risk evenly over the obstacles and steps (Boole's inequality), capped by any
    per-obstacle risk: the common practice; the moment planner allocates it optimally."""
    risks = {o.name: o.risk for o in problem.obstacles}
    if problem.mission_risk is not None and problem.obstacles:
        share = problem.mission_risk / (len(problem.obstacles) * problem.steps)
        risks = {name: min(r, share) for name, r in risks.items()}
    return risks
