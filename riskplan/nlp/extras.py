"""NLP variables beyond a transcription's own: the mission risk's allocation (one delta per
obstacle and step, Boole's row that sums them), and the moments bound's certificate: the
one-square h(q)^2 of :mod:`riskplan.bounds.moments`, whose coefficients are variables
(order/2 per step, >= 0), started at their best values for the starting point's moments."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from riskplan import bounds
from riskplan.compile.model import CompiledSystem


def one_square_value(c: Any, M: Any, scale: np.ndarray, C: Any) -> Any:
    """E[h(q)^2] at every step of ``c``, h(q) = 1 + sum_j C[j-1, r] (-q/s_r)^j with C >= 0 (NLP
    variables): a bound on Prob(q <= 0) for every distribution (h^2 >= 0, and h >= 1 where
    q <= 0), the one-square form of :mod:`riskplan.bounds.moments`. s_r is q's root mean
    square along the guess, so that C and the normalized moments are of order one."""
    d = c.order // 2
    E = [ca.sum1(ca.sparsify(ca.DM((c.powers[:, j, :] / scale[:, None] ** j).T)) * M) for j in range(2 * d + 1)]
    coefficients = [ca.DM.ones(1, len(c.steps))] + [C[j, :] for j in range(d)]
    value: Any = 0
    for a in range(d + 1):
        for b in range(d + 1):
            value = value + (-1) ** (a + b) * coefficients[a] * coefficients[b] * E[a + b]
    return value.T


def row_scales(c: Any, guess_moments: np.ndarray) -> np.ndarray:
    """q's root mean square at each step along the guess: the rows' normalization."""
    return np.sqrt(np.maximum(np.einsum("rn,rn->r", c.second, guess_moments[c.steps]), 1e-12))


def certificate_variables(system: CompiledSystem, constraints: list[int] | None) -> dict[int, Any]:
    """One-square coefficients (order/2 per step) of every selected moments-bound constraint."""
    return {ci: ca.MX.sym(f"c{ci}", c.order // 2, len(c.steps)) for ci, c in enumerate(system.constraints)
            if c.order > 2 and (constraints is None or ci in constraints)}


def certificate_starts(system: CompiledSystem, scales: dict[int, np.ndarray], moments: np.ndarray) -> np.ndarray:
    return np.concatenate([certificate_start(system, ci, moments, scale).ravel(order="F")
                           for ci, scale in scales.items()])


def certificate_start(system: CompiledSystem, ci: int, moments: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """The best one-square coefficients (d, steps) of constraint ``ci`` at ``moments``, in the
    NLP's units (q measured in ``scale`` at each step)."""
    from riskplan.bounds.moments import one_square_coefficients

    c = system.constraints[ci]
    d = c.order // 2
    assert c.powers is not None, "a moments-bound constraint carries E[q^j] rows"
    values = np.einsum("rjn,rn->rj", c.powers, moments[c.steps])   # E[q^j] per step
    out = np.zeros((d, len(c.steps)))
    for r, row in enumerate(values):
        s = np.sqrt(row[2]) if np.isfinite(row[2]) and row[2] > 0 else 1.0
        mu = row / s ** np.arange(len(row))
        if np.all(np.isfinite(mu)):
            out[:, r] = one_square_coefficients(mu)[0][1:] * (scale[r] / s) ** np.arange(1, d + 1)
    return out


@dataclass
class Extras:
    """Variables beyond the transcription's: the mission risk's allocation (one delta per
    obstacle and step, and the row that sums them) and the moments bound's certificate
    coefficients."""

    variables: tuple[Any, np.ndarray, np.ndarray, np.ndarray]
    allocated: dict[int, Any]
    allocation0: np.ndarray
    mission_rows: list[Any]
    certificates: dict[int, Any]
    scales: dict[int, np.ndarray]

    @classmethod
    def of(cls, system: CompiledSystem, variables, objective: Any, constraints: list[int] | None,
           risks: dict[int, float] | None, tolerance: float, widen: float, guess_moments: np.ndarray) -> Extras:
        allocated: dict[int, Any] = {}
        allocation0 = np.zeros(0)
        mission_rows: list[Any] = []
        if system.mission_risk is not None and objective.kind == "cost":
            allocated, allocation0, lower, upper, budget = allocation(system, constraints, risks, tolerance, widen)
            D = ca.vertcat(*allocated.values())
            variables = appended(variables, D, lower, upper, allocation0)
            mission_rows = [budget - ca.sum1(D)]   # Boole: the per-step risks sum to the mission's
        certificates = certificate_variables(system, constraints) if objective.kind == "cost" else {}
        scales = {ci: row_scales(system.constraints[ci], guess_moments) for ci in certificates}
        if certificates:
            C = ca.vertcat(*[ca.vec(v) for v in certificates.values()])
            variables = appended(variables, C, np.zeros(C.numel()), np.full(C.numel(), np.inf),
                                  certificate_starts(system, scales, guess_moments))
        return cls(variables, allocated, allocation0, mission_rows, certificates, scales)


def appended(variables: tuple[Any, np.ndarray, np.ndarray, np.ndarray], extra: Any, lower, upper, start):
    """(x, lbx, ubx, x0) with ``extra`` variables at the end."""
    x, lbx, ubx, x0 = variables
    return (ca.vertcat(x, extra), np.concatenate([lbx, lower]), np.concatenate([ubx, upper]),
            np.concatenate([x0, start]))


def allocation(system: CompiledSystem, constraints: list[int] | None, risks: dict[int, float] | None,
                tolerance: float, widen: float):
    """The mission risk's allocation: one variable per obstacle and step, between 0 and the
    obstacle's own risk (which the mission caps), starting from an even share; and the
    budget their sum must stay under (the mission risk less the NLP's margin)."""
    mission = float(system.mission_risk)  # type: ignore[arg-type]
    chosen = [(ci, c) for ci, c in enumerate(system.constraints)
              if c.kind == "obstacle" and (constraints is None or ci in constraints)]
    count = sum(len(c.steps) for _, c in chosen)
    allocated, lower, upper = {}, [], []
    for ci, c in chosen:
        cap = min(risks.get(ci, c.risk) if risks else c.risk, mission)
        allocated[ci] = ca.MX.sym(f"delta{ci}", len(c.steps))
        lower.append(np.full(len(c.steps), 1e-12))
        upper.append(np.full(len(c.steps), cap))
    lo, hi = np.concatenate(lower), np.concatenate(upper)
    start = np.minimum(np.full(count, mission / max(count, 1)), hi)
    return allocated, start, lo, hi, bounds.target_risk(mission, tolerance, widen)
