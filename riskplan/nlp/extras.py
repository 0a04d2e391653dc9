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
from riskplan.nlp.steps import functionals


def one_square_value(c: Any, M: Any, scale: np.ndarray, C: Any) -> Any:
    """E[h(q)^2] at every step of ``c``, h(q) = 1 + sum_j C[j-1, r] (-q/s_r)^j with C >= 0 (NLP
    variables): a bound on Prob(q <= 0) for every distribution (h^2 >= 0, and h >= 1 where
    q <= 0), the one-square form of :mod:`riskplan.bounds.moments`. s_r is q's root mean
    square along the guess, so that C and the normalized moments are of order one."""
    d = c.order // 2
    E = _normalized_powers(c, M, scale)
    coefficients = [ca.DM.ones(1, len(c.steps))] + [C[j, :] for j in range(d)]
    value: Any = 0
    for a in range(d + 1):
        for b in range(d + 1):
            value = value + (-1) ** (a + b) * coefficients[a] * coefficients[b] * E[a + b]
    return value.T


def full_value(c: Any, M: Any, scale: np.ndarray, X: Any) -> tuple[Any, list[Any]]:
    """E[g(t)] at every step for g = A^2 + B^2 (>= 0 everywhere), t = q/s_r, and the rows
    (= 0) of g - 1 = C^2 + D^2 + (-t)(E^2 + F^2) (>= 1 where q <= 0): the full certificate
    of :mod:`riskplan.bounds.squares`, whose six polynomials are the columns of ``X`` (NLP
    variables, one column per step; see :func:`full_layout`)."""
    d = c.order // 2
    A, B, C, D, E, F = (X[a:b, :] for a, b in full_layout(d))
    E_t = _normalized_powers(c, M, scale)
    g = _square_sum(2 * d, A, B)
    rest = _square_sum(2 * d, C, D)
    shifted = _square_sum(2 * d - 2, E, F)
    value: Any = 0
    for j in range(2 * d + 1):
        value = value + g[j] * E_t[j]
    matched = [g[j] - (1.0 if j == 0 else 0.0) - rest[j] + (shifted[j - 1] if 1 <= j <= 2 * d - 1 else 0.0)
               for j in range(2 * d + 1)]
    return value.T, [ca.vec(row) for row in matched]


def _normalized_powers(c: Any, M: Any, scale: np.ndarray) -> list[Any]:
    """E[(q/s_r)^j], j = 0..order, at every step (a row each), from the moment columns ``M``."""
    return [functionals(M, c.powers[:, j, :] / scale[:, None] ** j) for j in range(c.order + 1)]


def full_layout(d: int) -> list[tuple[int, int]]:
    """Rows of A, B, C, D, E, F in a full certificate's column. A and C have degree d, E
    degree d - 1; their partners B, D, F one degree less: a rotation of a pair (A, B) keeps
    A^2 + B^2 and can zero B's leading coefficient, and without that freedom IPOPT's steps
    do not crawl along it (52 iterations from a near start with it, see :func:`paired`)."""
    sizes = [d + 1, d, d + 1, d, d, d - 1]
    ends = np.cumsum(sizes)
    return [(int(e - n), int(e)) for e, n in zip(ends, sizes)]


def _square_sum(degree: int, *polys: Any) -> list[Any]:
    """Coefficients 0..degree of sum of the squares of ``polys`` (rows: coefficients; columns: steps)."""
    out: list[Any] = [0] * (degree + 1)
    for poly in polys:
        n = poly.shape[0]
        for a in range(n):
            for b in range(n):
                if a + b <= degree:
                    out[a + b] = out[a + b] + poly[a, :] * poly[b, :]
    return out


def full_start(system: CompiledSystem, ci: int, moments: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """The full certificate's polynomials (one column per step) for the best certificate g at
    ``moments`` (the one-square g where the optimal one is not found), in the NLP's units."""
    from riskplan.bounds import moments as mb
    from riskplan.bounds.squares import half_line_squares, two_squares

    c = system.constraints[ci]
    d = c.order // 2
    assert c.powers is not None, "a moments-bound constraint carries E[q^j] rows"
    values = np.einsum("rjn,rn->rj", c.powers, moments[c.steps])
    layout = full_layout(d)
    out = np.zeros((layout[-1][1], len(c.steps)))
    for r, row in enumerate(values):
        if not (np.all(np.isfinite(row)) and row[2] > 0):
            continue
        s = np.sqrt(row[2])
        mu = row / s ** np.arange(len(row))
        best = mb.certificate(mu)     # normalized moments: g in powers of q / s
        g = best.g if best is not None else mb._one_square_g(mb.one_square_coefficients(mu)[0], 1.0)
        rho = scale[r] / s        # t = q / scale = u s / scale: coefficients of u^j times rho^j
        A, B = paired(*two_squares(g))
        C, D, E, F = half_line_squares(np.r_[g[0] - 1.0, g[1:]])
        C, D = paired(C, D)
        E, F = paired(E, F)
        for (a, b), poly, extra in zip(layout, (A, B, C, D, E, F), (1, 1, 1, 1, rho**0.5, rho**0.5)):
            poly = np.r_[poly, np.zeros(b - a)][: b - a]
            out[a:b, r] = poly * rho ** np.arange(b - a) * extra
    return out


def paired(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) rotated so that B's leading coefficient (that of A's degree) is zero; A^2 + B^2
    is unchanged."""
    n = max(len(A), len(B))
    A, B = np.r_[A, np.zeros(n - len(A))], np.r_[B, np.zeros(n - len(B))]
    norm = float(np.hypot(A[-1], B[-1]))
    if norm == 0.0:
        return A, B
    c, s = A[-1] / norm, B[-1] / norm
    return c * A + s * B, -s * A + c * B


def row_scales(c: Any, guess_moments: np.ndarray) -> np.ndarray:
    """q's root mean square at each step along the guess: the rows' normalization."""
    return np.sqrt(np.maximum(np.einsum("rn,rn->r", c.second, guess_moments[c.steps]), 1e-12))


def certificate_variables(system: CompiledSystem, constraints: list[int] | None,
                          full: frozenset[int] = frozenset()) -> tuple[dict[int, Any], dict[int, Any]]:
    """The certificate variables of every selected moments-bound constraint: one-square
    coefficients (order/2 per step), or for those in ``full`` the full certificate's
    polynomials (see :func:`full_value`)."""
    chosen = [(ci, c) for ci, c in enumerate(system.constraints)
              if c.order > 2 and (constraints is None or ci in constraints)]
    return ({ci: ca.MX.sym(f"c{ci}", c.order // 2, len(c.steps)) for ci, c in chosen if ci not in full},
            {ci: ca.MX.sym(f"sos{ci}", full_layout(c.order // 2)[-1][1], len(c.steps)) for ci, c in chosen
             if ci in full})


def certificate_starts(system: CompiledSystem, scales: dict[int, np.ndarray], moments: np.ndarray,
                       full: frozenset[int] = frozenset()) -> np.ndarray:
    """The certificate variables' start at ``moments``: one-square coefficients, then the
    full certificates' polynomials (in that order, as :class:`Extras` appends them)."""
    parts = [certificate_start(system, ci, moments, scale).ravel(order="F")
             for ci, scale in scales.items() if ci not in full]
    parts += [full_start(system, ci, moments, scale).ravel(order="F") for ci, scale in scales.items() if ci in full]
    return np.concatenate(parts) if parts else np.zeros(0)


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
    full: dict[int, Any]
    #: every appended variable, in x's order (None when there are none)
    symbols: Any = None

    @classmethod
    def of(cls, system: CompiledSystem, variables, objective: Any, constraints: list[int] | None,
           risks: dict[int, float] | None, tolerance: float, widen: float, guess_moments: np.ndarray,
           full: frozenset[int] = frozenset()) -> Extras:
        allocated: dict[int, Any] = {}
        allocation0 = np.zeros(0)
        mission_rows: list[Any] = []
        symbols: list[Any] = []
        if system.mission_risk is not None and objective.kind == "cost":
            allocated, allocation0, lower, upper, budget = allocation(system, constraints, risks, tolerance, widen)
            D = ca.vertcat(*allocated.values())
            variables = appended(variables, D, lower, upper, allocation0)
            symbols.append(D)
            mission_rows = [budget - ca.sum1(D)]   # Boole: the per-step risks sum to the mission's
        certificates, squares = (certificate_variables(system, constraints, full) if objective.kind == "cost"
                                 else ({}, {}))
        scales = {ci: row_scales(system.constraints[ci], guess_moments) for ci in [*certificates, *squares]}
        if certificates or squares:
            start = certificate_starts(system, scales, guess_moments, full)
            C = ca.vertcat(*[ca.vec(v) for v in [*certificates.values(), *squares.values()]])
            n_one = sum(int(v.numel()) for v in certificates.values())
            lower = np.r_[np.zeros(n_one), np.full(C.numel() - n_one, -np.inf)]   # c >= 0; polynomials free
            variables = appended(variables, C, lower, np.full(C.numel(), np.inf), start)
            symbols.append(C)
        return cls(variables, allocated, allocation0, mission_rows, certificates, scales, squares,
                   ca.vertcat(*symbols) if symbols else None)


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
