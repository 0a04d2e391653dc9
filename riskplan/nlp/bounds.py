"""Concentration bounds on Prob(q <= 0) from E[q] and E[q^2] (paper eq. rc_s_2).

Both bounds depend on the moments only through rho = Var(q) / E[q^2] (when E[q] > 0):

- one-sided Vysochanskij-Petunin (q unimodal): B(rho) = max(4/9 rho, 4/3 rho - 1/3);
- Cantelli (distribution-free, jasour2021convex): B(rho) = rho.

B(rho) <= Delta is the pair of inequalities (4/9) Var <= Delta E[q^2] and
(4/3) Var <= (Delta + 1/3) E[q^2] for VP (the paper keeps only the first, which is the
whole set for Delta <= 1/6), and Var <= Delta/(1-Delta) E[q]^2 for Cantelli; with E[q] >= 0
each is rho <= rho_max(Delta), that is

    E[q] >= kappa * sqrt(E[q^2]),   kappa = sqrt(1 - rho_max(Delta)),

the form the NLP uses: homogeneous of degree one in q, convex in (E[q], E[q^2]), and with no
division.
"""

from __future__ import annotations

import math

import numpy as np

BOUNDS = ("vp", "cantelli")


def rho_max(risk: float, bound: str) -> float:
    """The largest Var/E[q^2] that the bound certifies at ``risk``."""
    if bound == "vp":
        return min(9.0 * risk / 4.0, (3.0 * risk + 1.0) / 4.0, 1.0)
    if bound == "cantelli":
        return min(risk, 1.0)
    raise ValueError(f"unknown bound {bound!r}")


def kappa(risk: float, bound: str) -> float:
    return math.sqrt(max(1.0 - rho_max(risk, bound), 0.0))


def risk_of_rho(rho: np.ndarray | float, bound: str) -> np.ndarray | float:
    if bound == "vp":
        return np.maximum(4.0 / 9.0 * rho, 4.0 / 3.0 * rho - 1.0 / 3.0)
    return rho


#: E[q]^2 may exceed E[q^2] by this much (relative) from rounding alone
HANKEL_TOLERANCE = 1e-12


def risk_bound(mean: np.ndarray | float, second: np.ndarray | float, bound: str) -> np.ndarray:
    """The bound on Prob(q <= 0). It is 1 (nothing certified) where E[q] <= 0, and where the
    numbers are not the moments of any distribution: NaN, E[q^2] <= 0, or E[q]^2 > E[q^2]
    beyond rounding (a negative variance)."""
    mean = np.asarray(mean, dtype=float)
    second = np.asarray(second, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        possible = (np.isfinite(mean) & np.isfinite(second) & (second > 0)
                    & (mean**2 <= second * (1.0 + HANKEL_TOLERANCE)))
        rho = np.where(possible, 1.0 - mean**2 / np.where(possible, second, 1.0), 1.0)
    rho = np.clip(rho, 0.0, 1.0)
    value = np.asarray(risk_of_rho(rho, bound), dtype=float)
    return np.where(possible & (mean > 0), np.minimum(value, 1.0), 1.0)


def risk_of_ratio(ratio: float, bound: str) -> float:
    """Bound for r = E[q]/sqrt(E[q^2]) (r <= 0 certifies nothing)."""
    if ratio <= 0:
        return 1.0
    return float(min(risk_of_rho(1.0 - min(ratio, 1.0) ** 2, bound), 1.0))


def paper_inequalities(mean: float, second: float, risk: float, bound: str) -> bool:
    """The inequalities as the issue and the paper write them (for cross-checking tests)."""
    var = second - mean**2
    if bound == "vp":
        return (4 / 9 * var <= risk * second + 1e-15 and 4 / 3 * var <= (risk + 1 / 3) * second + 1e-15
                and mean >= 0)
    return var <= risk / (1 - risk) * mean**2 + 1e-15 and mean >= 0


#: IPOPT's constraint-violation tolerance on the scaled rows, at most ...
CONSTRAINT_TOLERANCE = 1e-8
#: ... and at most this fraction of the smallest risk in the problem
CONSTRAINT_TOLERANCE_PER_RISK = 1e-3


def constraint_tolerance(risks: list[float]) -> float:
    return min([CONSTRAINT_TOLERANCE] + [CONSTRAINT_TOLERANCE_PER_RISK * r for r in risks if r > 0])


def target_risk(risk: float, tolerance: float, widen: float = 1.0) -> float:
    """The risk the NLP aims at: below ``risk`` by a margin that covers IPOPT's constraint
    tolerance (a row violated by v moves the bound by at most about 3 v) and the rounding of
    the final certification, so that an active constraint still ends certified."""
    return max(risk - widen * (1e-6 * risk + 3.0 * tolerance), 0.5 * risk)
