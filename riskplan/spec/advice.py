"""What a valid problem file may still have wrong: warnings that ``check`` prints."""

from __future__ import annotations

import math

from riskplan.spec.expressions import evaluate
from riskplan.spec.problem import Problem


def problem_warnings(problem: Problem) -> list[str]:
    """Each obstacle whose unsafe set {p <= 0} holds the initial mean (the sign convention
    written the other way round is the usual cause), and each control guess outside its
    bounds."""
    out = []
    env = {"t": 0.0, "k": 0.0, "dt": problem.dt, **{s: d.mean for s, d in problem.initial.items()},
           **{p: d.mean for p, d in problem.parameters.items()}}
    for o in problem.obstacles:
        try:
            value = float(evaluate(o.p.tree, env, math.sin, math.cos))
        except (ArithmeticError, ValueError):
            continue
        if value <= 0:
            out.append(f"{o.p.location}: obstacle '{o.name}' holds the initial mean (p = {value:.4g} <= 0 there, "
                       "and {p <= 0} is the unsafe set): if p is written positive inside, flip its sign")
    for c in problem.controls:
        if c.guess is None:
            continue
        values = c.guess if isinstance(c.guess, list) else [c.guess]
        outside = [v for v in values if (c.low is not None and v < c.low) or (c.high is not None and v > c.high)]
        if outside:
            bounds = f"[{'-inf' if c.low is None else f'{c.low:g}'}, {'inf' if c.high is None else f'{c.high:g}'}]"
            out.append(f"{problem.document.locate(('controls', c.name, 'guess'))}: the guess of '{c.name}' "
                       f"({outside[0]:g}{' and more' if len(outside) > 1 else ''}) lies outside its bounds "
                       f"{bounds}; the solver starts from it clipped to them")
    return out
