"""Moments over the parameters of one obstacle (or the goal) for deterministic states: what
a risk contour needs (:mod:`riskplan.verify.contour`), without a horizon or dynamics."""

from __future__ import annotations

import numpy as np

from riskplan.compile.augment import Augmenter
from riskplan.compile.model import ParameterMoments
from riskplan.compile.poly import Poly
from riskplan.compile.system import _expect_parameters, _overflow_is_input_error
from riskplan.errors import InputError, Location
from riskplan.spec.problem import Scene


def parameter_moments(problem: Scene, name: str, t: float = 0.0) -> ParameterMoments:
    """Moments over the parameters of an obstacle (or the goal) for deterministic states."""
    with _overflow_is_input_error(problem):
        return _parameter_moments(problem, name, t)


def _parameter_moments(problem: Scene, name: str, t: float) -> ParameterMoments:
    constraint = next((c for c in problem.constraints if c.name == name), None)
    if constraint is None:
        raise InputError(f"no obstacle named '{name}'", Location(problem.file),
                         "obstacles: " + ", ".join(o.name for o in problem.obstacles))
    aug = Augmenter(problem)
    expr = aug.rewrite(aug.sympify(constraint.p), "constraint", constraint.p)
    aug.build_space()
    q = aug.to_poly(expr, constraint.p)
    n_aug = len(aug.aug_names)
    known = _known_at(aug, t)

    def split(poly: Poly):
        poly = poly.substitute_constants(known)
        exps = poly.exponents()
        return exps[:, :n_aug], poly.coefs

    mean = split(_expect_parameters(problem, aug, q))
    second = split(_expect_parameters(problem, aug, q * q))
    used = [p for p in problem.parameters if p in constraint.p.symbols]
    by_parameter = None
    if len(used) == 1:
        col = aug.space.index(used[0])
        q_t = q.substitute_constants(known)
        exps = q_t.exponents()
        by_parameter = {}
        for power in np.unique(exps[:, col]):
            rows = exps[:, col] == power
            by_parameter[int(power)] = (exps[rows][:, :n_aug], q_t.coefs[rows])
    return ParameterMoments(list(aug.aug_names), mean, second, by_parameter, used[0] if len(used) == 1 else None)


def _known_at(aug: Augmenter, t: float) -> dict[int, float]:
    from riskplan.spec.expressions import evaluate, symbols

    values = {}
    for name, tree in zip(aug.known_names, aug.known_trees):
        if symbols(tree) <= {"t"}:  # controls and the reference cannot appear in an obstacle
            values[aug.space.index(name)] = float(evaluate(tree, {"t": t}, np.sin, np.cos))
    return values
