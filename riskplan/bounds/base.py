"""The interface every bound on Prob(q <= 0) implements, and the registry of bounds.

A bound here depends on the moments of q only through rho = Var(q) / E[q^2] (when
E[q] > 0): ``risk_of_rho`` is the bound as a function of rho, increasing, and ``rho_max``
its inverse at a risk. With E[q] >= 0, "bound <= risk" is rho <= rho_max(risk), that is

    E[q] >= kappa * sqrt(E[q^2]),   kappa = sqrt(1 - rho_max(risk)),

the form of the NLP rows: homogeneous of degree one in q and division-free.

Adding a bound: one module with a subclass, and one line in the registry
(``riskplan/bounds/__init__.py``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: E[q]^2 may exceed E[q^2] by this much (relative) from rounding alone
HANKEL_TOLERANCE = 1e-12


#: how a chance constraint can be written as NLP rows (see :meth:`Bound.rows`)
ROW_FORMS = ("sqrt", "quadratic", "smooth")
#: the "smooth" row's eps, on E[q^2] scaled to about 1 along the guess: at E[q^2] = 1 it
#: tightens the row by about eps^2 / 8
SMOOTH_ROW_EPS = 1e-4


class Bound:
    name = ""
    #: what "certified" means with this bound (the solution JSON's ``certification``)
    certification = ""
    #: a ratio E[q]/sqrt(E[q^2]) below kappa(risk) proves the risk out of reach (false for
    #: bounds that use more moments than these two)
    ratio_is_necessary = True

    def rho_max(self, risk: float) -> float:
        """The largest Var/E[q^2] that the bound certifies at ``risk``."""
        raise NotImplementedError

    def risk_of_rho(self, rho: np.ndarray | float) -> np.ndarray | float:
        raise NotImplementedError

    def kappa(self, risk: float) -> float:
        return math.sqrt(max(1.0 - self.rho_max(risk), 0.0))

    def rho_max_expr(self, risk: Any) -> Any:
        """:meth:`rho_max` of a CasADi expression (a risk the NLP allocates)."""
        raise NotImplementedError

    def kappa_expr(self, risk: Any) -> Any:
        import casadi as ca

        return ca.sqrt(ca.fmax(1.0 - self.rho_max_expr(risk), 0.0))

    def value(self, mean: np.ndarray | float, second: np.ndarray | float) -> np.ndarray:
        """The bound on Prob(q <= 0). It is 1 (nothing certified) where E[q] <= 0, and
        where the numbers are not the moments of any distribution: NaN, E[q^2] <= 0, or
        E[q]^2 > E[q^2] beyond rounding (a negative variance)."""
        mean = np.asarray(mean, dtype=float)
        second = np.asarray(second, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            possible = (np.isfinite(mean) & np.isfinite(second) & (second > 0)
                        & (mean**2 <= second * (1.0 + HANKEL_TOLERANCE)))
            rho = np.where(possible, 1.0 - mean**2 / np.where(possible, second, 1.0), 1.0)
        rho = np.clip(rho, 0.0, 1.0)
        value = np.asarray(self.risk_of_rho(rho), dtype=float)
        return np.where(possible & (mean > 0), np.minimum(value, 1.0), 1.0)

    def rows(self, mean: Any, second: Any, kappa: Any, form: str, delta: float,
             impossible_weight: float) -> list[Any]:
        """The NLP rows (>= 0) of "bound <= risk" on the scaled moments (CasADi
        expressions), in one of the ``ROW_FORMS``:

        - "sqrt": E[q] - kappa sqrt(E[q^2]) >= 0, with a penalty on a negative variance so
          that no impossible moments pass (single shooting, whose moments are a
          distribution's);
        - "quadratic": the pair E[q]^2 - kappa^2 E[q^2] >= 0, E[q] >= 0;
        - "smooth": E[q] - kappa h(E[q^2]) >= 0 with h(b) = sqrt((b + sqrt(b^2 + eps^2))/2),
          smooth and positive where E[q^2] is not (iterates whose moments need not be
          consistent) and h(b) >= sqrt(b), so the row is never looser than the sqrt row.
          The quadratic pair's first row is flat in E[q] where E[q] = 0: there IPOPT's
          restoration stalls ("Infeasible_Problem_Detected" from every start of
          tests/assets/homotopy/unicycle_two_posts in central moments; with this row the
          four starts converge in 21-54 iterations to single shooting's two plans)."""
        import casadi as ca

        if form == "quadratic":
            return [mean**2 - kappa**2 * (second + delta), mean]
        if form == "smooth":
            b = second + delta
            return [mean - kappa * ca.sqrt(0.5 * (b + ca.sqrt(b * b + SMOOTH_ROW_EPS**2)))]
        assert form == "sqrt", form
        impossible = impossible_weight * ca.fmax(mean**2 - second, 0) ** 2
        return [mean - kappa * ca.sqrt(ca.fmax(second, 0) + delta) - impossible]

