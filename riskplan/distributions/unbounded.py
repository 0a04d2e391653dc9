"""Distributions on a half-line or the whole line, and the constant: normal, gamma,
exponential, laplace, lognormal, Student t."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from riskplan.distributions.base import MOMENT_ACCURACY, Distribution
from riskplan.moments import (
    LOGNORMAL_TOLERANCE,
    STUDENT_TOLERANCE,
    MomentUndefined,
    _from_cumulants,
    _hermite,
    _lognormal_mixed,
    _shifted_mixed,
    _shifted_moment,
    _student_mixed,
    exact_shifted_moment,
)


@dataclass(frozen=True, eq=True)
class Normal(Distribution):
    mean_: float
    std_: float
    name = "normal"
    closed_form = True

    def raw_moment(self, p: int) -> float:
        # E[Z^j] = (j-1)!! for even j
        base = [0.0] * (p + 1)
        for j in range(0, p + 1, 2):
            base[j] = float(math.prod(range(j - 1, 0, -2))) if j else 1.0
        return _shifted_moment(p, self.mean_, self.std_, base)

    def _central(self, p: int) -> float:
        return float(self.std_**p * math.prod(range(p - 1, 0, -2))) if p % 2 == 0 else 0.0

    def _mixed(self, p: int, lam: float) -> complex:
        # E[Z^j e^{i b Z}] = i^j He_j(b) e^{-b^2/2}  (probabilists' Hermite polynomials)
        def base(j: int, b: float) -> complex:
            coef = np.zeros(j + 1)
            coef[j] = 1.0
            return complex((1j**j) * np.polynomial.hermite_e.hermeval(b, coef) * math.exp(-b * b / 2))

        return _shifted_mixed(p, lam, self.mean_, self.std_, base)

    def sample(self, rng, size):
        # rng.normal's arithmetic (mean + std z) in place: the same numbers
        z = rng.standard_normal(size)
        z *= self.std_
        z += self.mean_
        return z

    def cdf(self, x):
        from scipy.special import ndtr

        return ndtr((np.asarray(x) - self.mean_) / self.std_)

    def describe(self) -> str:
        return f"normal(mean={self.mean_:g}, std={self.std_:g})"


@dataclass(frozen=True, eq=True)
class Gamma(Distribution):
    shape: float
    scale: float
    loc: float = 0.0
    name = "gamma"

    @property
    def support(self):
        return (self.loc, math.inf)

    def raw_moment(self, p: int) -> float:
        return _gamma_raw(self.shape, self.scale, self.loc, p)

    def _central(self, p: int) -> float:
        # cumulants of a gamma: kappa_n = shape * scale^n * (n-1)!
        return _from_cumulants(p, lambda n: self.shape * self.scale**n * math.factorial(n - 1))

    def _mixed(self, p: int, lam: float) -> complex:
        k = self.shape

        def base(j: int, b: float) -> complex:
            rising = math.prod(k + r for r in range(j))
            return rising * (1 - 1j * b) ** (-(k + j))

        return _shifted_mixed(p, lam, self.loc, self.scale, base)

    def sample(self, rng, size):
        return self.loc + rng.gamma(self.shape, self.scale, size)

    def cdf(self, x):
        from scipy.special import gammainc

        z = np.maximum((np.asarray(x) - self.loc) / self.scale, 0.0)
        return gammainc(self.shape, z)


@dataclass(frozen=True, eq=True)
class Exponential(Gamma):
    name = "exponential"

    def __init__(self, scale: float, loc: float = 0.0):
        object.__setattr__(self, "shape", 1.0)
        object.__setattr__(self, "scale", scale)
        object.__setattr__(self, "loc", loc)

    def sample(self, rng, size):
        return self.loc + rng.exponential(self.scale, size)

    def describe(self) -> str:
        return f"exponential(scale={self.scale:g}, loc={self.loc:g})"


@dataclass(frozen=True, eq=True)
class Laplace(Distribution):
    loc: float
    scale: float
    name = "laplace"
    closed_form = True

    def raw_moment(self, p: int) -> float:
        base = [float(math.factorial(j)) if j % 2 == 0 else 0.0 for j in range(p + 1)]
        return _shifted_moment(p, self.loc, self.scale, base)

    def _central(self, p: int) -> float:
        return float(math.factorial(p) * self.scale**p) if p % 2 == 0 else 0.0

    def _mixed(self, p: int, lam: float) -> complex:
        def base(j: int, b: float) -> complex:
            f = math.factorial(j)
            return 0.5 * (f / (1 - 1j * b) ** (j + 1) + (-1) ** j * f / (1 + 1j * b) ** (j + 1))

        return _shifted_mixed(p, lam, self.loc, self.scale, base)

    def sample(self, rng, size):
        return rng.laplace(self.loc, self.scale, size)

    def cdf(self, x):
        z = (np.asarray(x) - self.loc) / self.scale
        return np.where(z < 0, 0.5 * np.exp(np.minimum(z, 0)), 1 - 0.5 * np.exp(-np.maximum(z, 0)))


@dataclass(frozen=True, eq=True)
class LogNormal(Distribution):
    mu: float
    sigma: float
    name = "lognormal"

    @property
    def support(self):
        return (0.0, math.inf)

    def raw_moment(self, p: int) -> float:
        return math.exp(p * self.mu + 0.5 * p * p * self.sigma**2)

    def moment_accuracy(self, p: int, trigonometric: bool) -> float:
        """With cos/sin of w: the contour integral's stated accuracy; without: exp of an
        argument a = p mu + p^2 sigma^2 / 2 rounded to |a| units (4 to spare)."""
        if trigonometric:
            return LOGNORMAL_TOLERANCE
        argument = abs(p * self.mu) + 0.5 * p * p * self.sigma**2
        return max(MOMENT_ACCURACY, 4.0 * 2.0**-53 * (argument + 1.0))

    def _central(self, p: int) -> float:
        m = self.mean
        if self.sigma >= 0.3:
            # E[(Y - 1)^p], Y = w/m with E[Y^i] = exp(sigma^2 i (i-1) / 2): the largest term dominates
            s2 = self.sigma**2
            total = sum(math.comb(p, i) * (-1) ** (p - i) * math.exp(0.5 * s2 * i * (i - 1)) for i in range(p + 1))
            return float(m**p * total)
        z, w = _hermite(120)
        return float(m**p * np.sum(w * np.expm1(self.sigma * z - 0.5 * self.sigma**2) ** p))

    def _mixed(self, p: int, lam: float) -> complex:
        return _lognormal_mixed(self.mu, self.sigma, p, lam)

    def sample(self, rng, size):
        return rng.lognormal(self.mu, self.sigma, size)

    def cdf(self, x):
        from scipy.special import ndtr

        x = np.asarray(x, dtype=float)
        with np.errstate(divide="ignore"):
            return np.where(x > 0, ndtr((np.log(np.maximum(x, 1e-300)) - self.mu) / self.sigma), 0.0)


@dataclass(frozen=True, eq=True)
class StudentT(Distribution):
    """loc + scale T, T Student t with ``df`` degrees of freedom: heavy tails, whose moments
    of order df and above are infinite (:attr:`moment_limit`); asking for one raises
    :class:`~riskplan.moments.MomentUndefined`."""

    df: float
    loc: float = 0.0
    scale: float = 1.0
    name = "student_t"

    @property
    def moment_limit(self) -> int:
        return math.ceil(self.df)

    def _standard(self, j: int) -> float:
        """E[T^j] = df^(j/2) prod_{i <= j/2} (2i - 1) / (df - 2i) for even j < df."""
        if j >= self.df:
            raise MomentUndefined(self, j)
        if j % 2:
            return 0.0
        value = 1.0
        for i in range(1, j // 2 + 1):
            value *= self.df * (2 * i - 1) / (self.df - 2 * i)
        return value

    def raw_moment(self, p: int) -> float:
        return _shifted_moment(p, self.loc, self.scale, [self._standard(j) for j in range(p + 1)])

    @property
    def mean(self) -> float:
        return self.loc

    @property
    def std(self) -> float:
        return self.scale * math.sqrt(self.df / (self.df - 2.0))

    def _central(self, p: int) -> float:
        return self.scale**p * self._standard(p)

    def moment_accuracy(self, p: int, trigonometric: bool) -> float:
        return STUDENT_TOLERANCE if trigonometric else MOMENT_ACCURACY

    def _mixed(self, p: int, lam: float) -> complex:
        if p >= self.df:
            raise MomentUndefined(self, p)
        return _shifted_mixed(p, lam, self.loc, self.scale, lambda j, b: _student_mixed(float(self.df), j, b))

    def sample(self, rng, size):
        z = rng.standard_t(self.df, size)
        z *= self.scale
        z += self.loc
        return z

    def cdf(self, x):
        from scipy.special import stdtr

        return stdtr(self.df, (np.asarray(x, dtype=float) - self.loc) / self.scale)


@dataclass(frozen=True, eq=True)
class Constant(Distribution):
    value: float
    name = "constant"

    @property
    def support(self):
        return (self.value, self.value)

    def raw_moment(self, p: int) -> float:
        return self.value**p

    def _central(self, p: int) -> float:
        return 0.0

    def _mixed(self, p: int, lam: float) -> complex:
        return self.value**p * complex(np.exp(1j * lam * self.value))

    def sample(self, rng, size):
        return np.full(size, self.value)

    def cdf(self, x):
        return (np.asarray(x) >= self.value).astype(float)


@functools.lru_cache(maxsize=4096)
def _gamma_raw(shape: float, scale: float, loc: float, p: int) -> float:
    from fractions import Fraction

    k = Fraction(shape)
    return exact_shifted_moment(p, loc, scale, lambda r: k + r)
