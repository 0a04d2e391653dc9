"""A moments-bound constraint at the order its certification can use.

At each step the certification bounds Prob(q <= 0) with the most moments of q whose Hankel
matrix is positive definite by more than their error estimate
(:func:`riskplan.solve.certify._usable_moments`). Where that estimate is large, as for the
moments of high powers of an angle's sin and cos (their transition cancels in
sin^2 = 1 - cos^2), it uses fewer moments than the constraint's order, and its bound is the
weaker bound of those, while the NLP bounds the constraint with all of them: IPOPT then
converges to a plan the certification does not accept. Measured on a unicycle with a post on
its path at risk 0.001 and its goal at 0.1, order 4: the goal's one-square bound in the NLP
0.0916, the certified bound 0.1358 from two moments, and no start certified. So where a
start's plan falls short so, the planner solves once more from it with each such constraint
at the order the certification could use at the steps where it falls short (then the goal
0.0997, the post 0.00095, certified; Monte Carlo: the post not hit in 4e6 samples, the goal
missed by 1.1%). A bound from fewer moments is as valid; the solution says which
constraints were certified so (:func:`lowered_warnings`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from riskplan.compile.model import CompiledSystem


def usable_orders(cert: Any) -> dict[int, int]:
    """The moments-bound constraints (by index) that exceed their risk at a step where the
    certification used fewer moments than their order, each with the lowest order it used
    at those steps."""
    out: dict[int, int] = {}
    for ci, c in enumerate(cert.constraints):
        if c.order <= 2 or not c.certificates:
            continue
        used = [_order_used(g) for r, g in enumerate(c.certificates)
                if g is not None and c.upper[r] > c.risk and _order_used(g) < c.order]
        if used:
            out[ci] = min(used)
    return out


def _order_used(certificate: Any) -> int:
    """The moments of q a step's certificate was built from: E[q^j], j <= this."""
    return len(certificate.moments) - 1


def lowered(system: CompiledSystem, orders: dict[int, int]) -> CompiledSystem:
    """``system`` with constraint ``i`` at order ``orders[i]`` (its rows of E[q^j] cut)."""
    def cut(c: Any, order: int) -> Any:
        if order <= 2:
            return dataclasses.replace(c, order=2, powers=None, powers_mag=None)
        return dataclasses.replace(c, order=order, powers=c.powers[:, : order + 1],
                                   powers_mag=None if c.powers_mag is None else c.powers_mag[:, : order + 1])

    constraints = [cut(c, orders[i]) if i in orders else c for i, c in enumerate(system.constraints)]
    return dataclasses.replace(system, constraints=constraints)


def lowered_warnings(asked: CompiledSystem, kept: CompiledSystem) -> list[str]:
    """What the user should know where the kept plan's system bounds a constraint with fewer
    moments of q than the compiled problem."""
    orders = {c.name: c.order for c in asked.constraints}
    return [f"{c.name}: certified with {c.order} moments of q, not the {orders[c.name]} asked: at the plans "
            f"tried, the error estimate of E[q^j] up to j = {orders[c.name]} left their Hankel matrix not "
            "positive definite, so the plan was solved for the bound that could be certified"
            for c in kept.constraints if c.name in orders and c.order < orders[c.name]]


def fewer_moments(c: Any, steps: list[int]) -> str | None:
    """Why a moments-bound constraint's bound is what it is at the worst of ``steps``, where
    the certification used fewer moments of q there than its order; else None."""
    if c.order <= 2 or not c.certificates:
        return None
    r = max((c.steps.index(k) for k in steps), key=lambda i: c.upper[i])
    g = c.certificates[r]
    if g is None or _order_used(g) >= c.order:
        return None
    return (f"from {_order_used(g)} of its {c.order} moments of q at step {c.steps[r]}: the error estimate of "
            "the others left their Hankel matrix not positive definite")
