"""Distributions with exact moments: one registry for noise, initial states and parameters.

Every distribution supplies

- ``raw_moment(p)``: E[w^p], in closed form;
- ``mixed_moment(p, lam)``: E[w^p exp(i lam w)] as a complex number. Polynomial-trigonometric
  moments E[w^p cos^a(f w) sin^b(f w)] follow from it by writing cos and sin as exponentials
  (the paper's Lemmas 1 and 2 are the cases f = 1). Closed form through the characteristic
  function where it is known (normal, gamma, exponential, laplace, constant), otherwise
  Gauss quadrature matched to the density (Gauss-Legendre for uniform and truncated
  normal, Gauss-Jacobi for beta, Gauss-Hermite in log space for lognormal);
- ``sample(rng, size)``: draws with a numpy Generator (no scipy.stats on that path).

Nothing here samples to compute a moment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from riskplan.moments import (  # noqa: F401  (trig_moment and the accuracy names are part of this API)
    LOGNORMAL_TOLERANCE,
    MomentAccuracyError,
    _from_cumulants,
    _hermite,
    _jacobi,
    _legendre,
    _lognormal_mixed,
    _nodes_needed,
    _quadrature_mixed,
    _shifted_mixed,
    _shifted_moment,
    trig_moment,
)


class Distribution:
    name: str = ""
    #: interval that holds all the mass (or +-inf)
    support: tuple[float, float] = (-math.inf, math.inf)

    def raw_moment(self, p: int) -> float:
        raise NotImplementedError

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


@dataclass(frozen=True, eq=True)
class Uniform(Distribution):
    low: float
    high: float
    name = "uniform"

    @property
    def support(self):  # type: ignore[override]
        return (self.low, self.high)

    def raw_moment(self, p: int) -> float:
        a, b = self.low, self.high
        return (b ** (p + 1) - a ** (p + 1)) / ((p + 1) * (b - a))

    @property
    def mean(self) -> float:
        # not from raw_moment(1) = (b^2 - a^2) / (2 (b - a)), which cancels far from 0
        return 0.5 * (self.low + self.high)

    def _central(self, p: int) -> float:
        half = 0.5 * (self.high - self.low)
        return half**p / (p + 1) if p % 2 == 0 else 0.0

    def _mixed(self, p: int, lam: float) -> complex:
        a, b = self.low, self.high
        x, w = _legendre(_nodes_needed(p, lam, b - a))
        nodes = 0.5 * (b - a) * x + 0.5 * (a + b)
        return _quadrature_mixed(nodes, w, p, lam)

    def sample(self, rng, size):
        return rng.uniform(self.low, self.high, size)

    def cdf(self, x):
        return np.clip((np.asarray(x) - self.low) / (self.high - self.low), 0.0, 1.0)


@dataclass(frozen=True, eq=True)
class Normal(Distribution):
    mean_: float
    std_: float
    name = "normal"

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
            return (1j**j) * np.polynomial.hermite_e.hermeval(b, coef) * math.exp(-b * b / 2)

        return _shifted_mixed(p, lam, self.mean_, self.std_, base)

    def sample(self, rng, size):
        return rng.normal(self.mean_, self.std_, size)

    def cdf(self, x):
        from scipy.special import ndtr

        return ndtr((np.asarray(x) - self.mean_) / self.std_)

    def describe(self) -> str:
        return f"normal(mean={self.mean_:g}, std={self.std_:g})"


@dataclass(frozen=True, eq=True)
class Beta(Distribution):
    a: float
    b: float
    low: float = 0.0
    high: float = 1.0
    name = "beta"

    @property
    def support(self):  # type: ignore[override]
        return (self.low, self.high)

    def raw_moment(self, p: int) -> float:
        base = [1.0]
        for r in range(p):
            base.append(base[-1] * (self.a + r) / (self.a + self.b + r))
        return _shifted_moment(p, self.low, self.high - self.low, base)

    def _central(self, p: int) -> float:
        # in exact rational arithmetic (the floats a, b are exact binary fractions): the
        # binomial sum over raw moments cancels for a concentrated beta, fractions do not
        from fractions import Fraction

        a, b = Fraction(self.a), Fraction(self.b)
        mean = a / (a + b)
        raw, total = Fraction(1), Fraction(0)
        for j in range(p + 1):
            total += math.comb(p, j) * raw * (-mean) ** (p - j)
            raw *= (a + j) / (a + b + j)
        return float(total) * (self.high - self.low) ** p

    def _mixed(self, p: int, lam: float) -> complex:
        width = self.high - self.low
        if abs(lam * width) <= 16.0:
            return _shifted_mixed(p, lam, self.low, width, self._standard_mixed)
        # strong oscillation: Gauss-Jacobi with the beta weight (scipy's weights lose
        # accuracy for exponents near -1 as the rule grows, about 2e-11 at 60 nodes there)
        n = _nodes_needed(p, lam, width)
        x, w = _jacobi(n, self.b - 1.0, self.a - 1.0)
        nodes = self.low + width * (x + 1.0) / 2.0
        return _quadrature_mixed(nodes, w, p, lam)

    def _standard_mixed(self, j: int, beta: float) -> complex:
        """E[U^j e^{i beta U}] for the standard beta, by the exponential series: the terms
        (i beta)^n / n! E[U^(n+j)] peak near n = |beta|, so at |beta| <= 16 the sum keeps
        about 1e-16 e^|beta| of E[U^j]."""
        moment = 1.0
        for r in range(j):
            moment *= (self.a + r) / (self.a + self.b + r)
        total = 0j
        term = 1.0 + 0j
        for n in range(400):
            total += term * moment
            term *= 1j * beta / (n + 1)
            moment *= (self.a + j + n) / (self.a + self.b + j + n)
            if abs(term) * moment < 1e-18 * abs(total) and n > abs(beta):
                break
        return total

    def sample(self, rng, size):
        return self.low + (self.high - self.low) * rng.beta(self.a, self.b, size)

    def cdf(self, x):
        from scipy.special import betainc

        u = np.clip((np.asarray(x) - self.low) / (self.high - self.low), 0.0, 1.0)
        return betainc(self.a, self.b, u)


@dataclass(frozen=True, eq=True)
class Gamma(Distribution):
    shape: float
    scale: float
    loc: float = 0.0
    name = "gamma"

    @property
    def support(self):  # type: ignore[override]
        return (self.loc, math.inf)

    def raw_moment(self, p: int) -> float:
        base = [1.0]
        for r in range(p):
            base.append(base[-1] * (self.shape + r))
        return _shifted_moment(p, self.loc, self.scale, base)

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
class TruncNormal(Distribution):
    mean_: float
    std_: float
    low: float
    high: float
    name = "truncnormal"

    @property
    def support(self):  # type: ignore[override]
        return (self.low, self.high)

    def _standard_bounds(self) -> tuple[float, float, float]:
        from scipy.special import ndtr

        alpha = (self.low - self.mean_) / self.std_
        beta = (self.high - self.mean_) / self.std_
        mass = float(ndtr(beta) - ndtr(alpha))
        return alpha, beta, mass

    def mass(self) -> float:
        return self._standard_bounds()[2]

    def raw_moment(self, p: int) -> float:
        # standard truncated normal: m_j = (j-1) m_{j-2} - [b^{j-1} phi(b) - a^{j-1} phi(a)] / Z
        alpha, beta, mass = self._standard_bounds()

        def phi(z: float) -> float:
            return math.exp(-z * z / 2) / math.sqrt(2 * math.pi) if math.isfinite(z) else 0.0

        def power(z: float, j: int) -> float:
            return 0.0 if not math.isfinite(z) else z**j

        base = [1.0]
        for j in range(1, p + 1):
            prev2 = base[j - 2] if j >= 2 else 0.0
            edge = power(beta, j - 1) * phi(beta) - power(alpha, j - 1) * phi(alpha)
            base.append((j - 1) * prev2 - edge / mass)
        return _shifted_moment(p, self.mean_, self.std_, base)

    def _rule(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Gauss-Legendre nodes on the support (clipped at 12 std) weighted by the density."""
        lo = max(self.low, self.mean_ - 12 * self.std_)
        hi = min(self.high, self.mean_ + 12 * self.std_)
        x, w = _legendre(n)
        nodes = 0.5 * (hi - lo) * x + 0.5 * (hi + lo)
        weights = w * np.exp(-0.5 * ((nodes - self.mean_) / self.std_) ** 2)
        return nodes, weights / weights.sum()

    def _central(self, p: int) -> float:
        nodes, weights = self._rule(128 + p)
        centre = float(np.sum(weights * nodes))
        return float(np.sum(weights * (nodes - centre) ** p))

    def _mixed(self, p: int, lam: float) -> complex:
        lo = max(self.low, self.mean_ - 12 * self.std_)
        hi = min(self.high, self.mean_ + 12 * self.std_)
        nodes, weights = self._rule(_nodes_needed(p, lam, hi - lo) + 64)
        return _quadrature_mixed(nodes, weights, p, lam)

    def sample(self, rng, size):
        from scipy.special import ndtr, ndtri

        a = ndtr((self.low - self.mean_) / self.std_)
        b = ndtr((self.high - self.mean_) / self.std_)
        u = rng.uniform(a, b, size)
        return np.clip(self.mean_ + self.std_ * ndtri(u), self.low, self.high)

    def cdf(self, x):
        from scipy.special import ndtr

        a = ndtr((self.low - self.mean_) / self.std_)
        b = ndtr((self.high - self.mean_) / self.std_)
        z = ndtr((np.clip(np.asarray(x), self.low, self.high) - self.mean_) / self.std_)
        return (z - a) / (b - a)

    def describe(self) -> str:
        return (
            f"truncnormal(mean={self.mean_:g}, std={self.std_:g}, "
            f"low={self.low:g}, high={self.high:g})"
        )


@dataclass(frozen=True, eq=True)
class LogNormal(Distribution):
    mu: float
    sigma: float
    name = "lognormal"

    @property
    def support(self):  # type: ignore[override]
        return (0.0, math.inf)

    def raw_moment(self, p: int) -> float:
        return math.exp(p * self.mu + 0.5 * p * p * self.sigma**2)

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
class Constant(Distribution):
    value: float
    name = "constant"

    @property
    def support(self):  # type: ignore[override]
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
