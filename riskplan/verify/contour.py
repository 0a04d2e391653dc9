"""Risk contours for a deterministic state (paper Example 2, Fig. RC1).

On a grid of states, the true risk Prob(p(x, w) <= 0) is compared with the sets that the
VP and Cantelli bounds certify from E_w[p] and E_w[p^2]. When p is affine in a single
parameter w, p = a(x) + b(x) w, the true risk is exact from w's distribution function;
otherwise it is estimated from parameter samples.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from riskplan.bounds import risk_bound
from riskplan.compile.model import ParameterMoments
from riskplan.compile.scene import parameter_moments
from riskplan.errors import InputError, Location
from riskplan.spec.expressions import evaluate
from riskplan.spec.problem import Problem, Scene

FALLBACK_SAMPLES = 4000


def risk_contours(problem: Scene, levels: list[float], axes: tuple[str, ...] | None = None,
                  xlim: tuple[float, float] = (-1.0, 1.0), ylim: tuple[float, float] = (-1.0, 1.0),
                  resolution: int = 200, obstacle: str | None = None, t: float = 0.0,
                  seed: int = 0) -> dict[str, Any]:
    if not problem.obstacles:
        raise InputError("contour needs an obstacle", Location(problem.file, "obstacles"))
    name = obstacle or problem.obstacles[0].name
    axes = axes or tuple(problem.states[:2])
    if len(axes) != 2 or any(a not in problem.states for a in axes):
        raise InputError(f"--axes must name two states of the problem (states: {', '.join(problem.states)})")
    gx, gy = np.meshgrid(np.linspace(*xlim, resolution), np.linspace(*ylim, resolution))
    grids = {s: np.zeros_like(gx) for s in problem.states}
    grids[axes[0]], grids[axes[1]] = gx, gy
    pm = parameter_moments(problem, name, t)
    mean = ParameterMoments.evaluate(pm.mean, grids, pm.states)
    second = ParameterMoments.evaluate(pm.second, grids, pm.states)
    true_risk, method = _true_risk(problem, name, pm, grids, t, seed)
    return {
        "obstacle": name, "axes": list(axes), "levels": levels, "grid": (gx, gy),
        "mean": mean, "second": second, "true_risk": true_risk, "true_risk_method": method,
        "vp": risk_bound(mean, second, "vp"), "cantelli": risk_bound(mean, second, "cantelli"),
    }


def _true_risk(problem: Scene, name: str, pm: ParameterMoments, grids, t: float, seed: int):
    if pm.by_parameter is not None and pm.parameter is not None and set(pm.by_parameter) <= {0, 1}:
        dist = problem.parameters[pm.parameter]
        a = ParameterMoments.evaluate(pm.by_parameter.get(0, (np.zeros((0, len(pm.states)), int), np.zeros(0))),
                                      grids, pm.states)
        b = ParameterMoments.evaluate(pm.by_parameter[1], grids, pm.states)
        with np.errstate(divide="ignore", invalid="ignore"):
            threshold = np.where(b != 0, -a / np.where(b != 0, b, 1.0), 0.0)
        below = dist.cdf(threshold)
        risk = np.where(b > 0, below, np.where(b < 0, 1.0 - below, (a <= 0).astype(float)))
        return risk, f"exact ({pm.parameter} enters affinely: distribution function)"
    constraint = next(c for c in problem.constraints if c.name == name)
    rng = np.random.default_rng(seed)
    draws = {p: d.sample(rng, FALLBACK_SAMPLES) for p, d in problem.parameters.items()}
    risk = np.zeros_like(next(iter(grids.values())))
    flat = {s: g.ravel() for s, g in grids.items()}
    counts = np.zeros(flat[problem.states[0]].shape)
    dt = problem.dt if isinstance(problem, Problem) else 1.0
    for j in range(FALLBACK_SAMPLES):
        env = {"t": t, "k": 0.0, "dt": dt, **flat, **{p: v[j] for p, v in draws.items()}}
        counts += np.broadcast_to(evaluate(constraint.p.tree, env, np.sin, np.cos) <= 0, counts.shape)
    risk = (counts / FALLBACK_SAMPLES).reshape(risk.shape)
    return risk, f"estimated from {FALLBACK_SAMPLES} parameter samples"
