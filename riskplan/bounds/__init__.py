"""Bounds on Prob(q <= 0) from the moments of q, by name: ``vp`` (one-sided
Vysochanskij-Petunin, q unimodal), ``cantelli`` (distribution-free, two moments) and
``moments`` (the best bound from 4, 6 or 8 moments, distribution-free). The interface is
:class:`~riskplan.bounds.base.Bound`; the registry below holds one instance of each."""

from __future__ import annotations

import numpy as np

from riskplan.bounds.base import HANKEL_TOLERANCE, Bound
from riskplan.bounds.cantelli import Cantelli
from riskplan.bounds.moments import Moments
from riskplan.bounds.vp import VysochanskijPetunin

#: the registry: name -> bound, in the order the schema lists them
REGISTRY: dict[str, Bound] = {b.name: b for b in (VysochanskijPetunin(), Cantelli(), Moments())}
BOUNDS = tuple(REGISTRY)

__all__ = ["BOUNDS", "HANKEL_TOLERANCE", "REGISTRY", "Bound", "constraint_tolerance", "get", "kappa",
           "paper_inequalities", "rho_max", "risk_bound", "risk_of_ratio", "risk_of_rho", "target_risk"]


def get(name: str) -> Bound:
    return REGISTRY[name]


def rho_max(risk: float, bound: str) -> float:
    """The largest Var/E[q^2] that the bound certifies at ``risk``."""
    return get(bound).rho_max(risk)


def kappa(risk: float, bound: str) -> float:
    return get(bound).kappa(risk)


def risk_of_rho(rho: np.ndarray | float, bound: str) -> np.ndarray | float:
    return get(bound).risk_of_rho(rho)


def risk_bound(mean: np.ndarray | float, second: np.ndarray | float, bound: str) -> np.ndarray:
    """The bound on Prob(q <= 0); 1 where nothing is certified (see :meth:`Bound.value`)."""
    return get(bound).value(mean, second)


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


def margin_unit(risk: float, tolerance: float) -> float:
    """The margin below ``risk`` that ``widen`` = 1 leaves (see :func:`target_risk`)."""
    return 1e-6 * risk + 3.0 * tolerance


def target_risk(risk: float, tolerance: float, widen: float = 1.0) -> float:
    """The risk the NLP aims at: below ``risk`` by a margin that covers IPOPT's constraint
    tolerance (a row violated by v moves the bound by at most about 3 v) and the rounding of
    the final certification, so that an active constraint still ends certified."""
    return max(risk - widen * margin_unit(risk, tolerance), 0.5 * risk)
