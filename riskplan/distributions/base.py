"""The interface every distribution implements."""

from __future__ import annotations

import math

import numpy as np

#: the relative accuracy stated for the moments of every distribution in closed form or by
#: a Gauss rule matched to its density (riskplan.moments), unless it states its own
MOMENT_ACCURACY = 1e-14


def closed_form_accuracy(p: int) -> float:
    """The relative accuracy stated for a central moment in closed form (a power times an
    integer product): p + 4 units of rounding (E[w^0] = 1 is exact); measured against 60-digit
    arithmetic for the uniform, normal and Laplace central moments, p <= 100, spreads 1e-3
    to 17: at most 0.145 (p + 4) units."""
    return (p + 4) * 2.0**-53 if p else 0.0


class Distribution:
    name: str = ""
    #: central moments in closed form (a power times an integer product), within
    #: closed_form_accuracy; then raw moments too where the mean is 0
    closed_form: bool = False

    @property
    def support(self) -> tuple[float, float]:
        """The interval that holds all the mass (or +-inf)."""
        return (-math.inf, math.inf)

    @property
    def moment_limit(self) -> int | None:
        """The smallest p with E[|w|^p] infinite (None: every moment is finite)."""
        return None

    def raw_moment(self, p: int) -> float:
        raise NotImplementedError

    def moment_accuracy(self, p: int, trigonometric: bool) -> float:
        """The relative accuracy (against E[|w|^p]) stated for E[w^p ...] with (``trigonometric``)
        or without cos/sin factors of w: what the certification perturbs the transition's
        coefficients by (:func:`riskplan.compile.groups.coefficient_accuracy`). Centred at 0, a
        closed-form distribution's raw moment is its central one."""
        if self.closed_form and not trigonometric and self.mean == 0.0:
            return closed_form_accuracy(p)
        return MOMENT_ACCURACY

    def central_accuracy(self, p: int) -> float:
        """The relative accuracy stated for E[(w - E[w])^p] (the series of
        :func:`riskplan.moments.trig_moment_with_error` sums them)."""
        return closed_form_accuracy(p) if self.closed_form else self.moment_accuracy(p, False)

    def mixed_moment(self, p: int, lam: float) -> complex:
        if lam == 0.0:
            return complex(self.raw_moment(p))
        return self._mixed(p, lam)

    def _mixed(self, p: int, lam: float) -> complex:
        raise NotImplementedError

    def sample(self, rng: np.random.Generator, size: int) -> np.ndarray:
        raise NotImplementedError

    def central_moment(self, p: int) -> float:
        """E[(w - E[w])^p], computed without expanding raw moments (which cancel
        catastrophically when the mean is large against the spread)."""
        if p == 0:
            return 1.0
        if p == 1:
            return 0.0
        return self._central(p)

    def _central(self, p: int) -> float:
        raise NotImplementedError

    @property
    def mean(self) -> float:
        return self.raw_moment(1)

    @property
    def std(self) -> float:
        return math.sqrt(max(self.raw_moment(2) - self.raw_moment(1) ** 2, 0.0))

    def cdf(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def describe(self) -> str:
        fields = ", ".join(f"{k}={v:g}" for k, v in vars(self).items())
        return f"{self.name}({fields})"
