"""Distributions on a bounded interval: uniform, beta, truncated normal (quadrature or exact
recursions where no characteristic function is at hand)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from riskplan.distributions.base import Distribution
from riskplan.moments import (
    _jacobi,
    _legendre,
    _nodes_needed,
    _quadrature_mixed,
    _shifted_mixed,
    exact_shifted_moment,
)


@dataclass(frozen=True, eq=True)
class Uniform(Distribution):
    low: float
    high: float
    name = "uniform"
    closed_form = True

    @property
    def support(self):
        return (self.low, self.high)

    def raw_moment(self, p: int) -> float:
        # E[(m + h U)^p], U uniform on [-1, 1]: only even powers of U, so every term has the
        # sign of m^p and nothing cancels ((b^(p+1) - a^(p+1)) / ((p+1)(b-a)) lost 7e-14 of
        # E[w^2] on [1000, 1000.1])
        m, h = self.mean, 0.5 * (self.high - self.low)
        return float(sum(math.comb(p, j) * m ** (p - j) * h**j / (j + 1) for j in range(0, p + 1, 2)))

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
        # rng.uniform's own arithmetic (low + (high - low) u) on the draws, in place: the
        # same numbers, without its temporaries (0.33 -> 0.2 ms per 65,536)
        u = rng.random(size)
        u *= self.high - self.low
        u += self.low
        return u

    def cdf(self, x):
        return np.clip((np.asarray(x) - self.low) / (self.high - self.low), 0.0, 1.0)


@dataclass(frozen=True, eq=True)
class Beta(Distribution):
    a: float
    b: float
    low: float = 0.0
    high: float = 1.0
    name = "beta"

    @property
    def support(self):
        return (self.low, self.high)

    def raw_moment(self, p: int) -> float:
        return _beta_raw(self.a, self.b, self.low, self.high, p)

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
        u = rng.beta(self.a, self.b, size)
        u *= self.high - self.low
        u += self.low
        return u

    def cdf(self, x):
        from scipy.special import betainc

        u = np.clip((np.asarray(x) - self.low) / (self.high - self.low), 0.0, 1.0)
        return betainc(self.a, self.b, u)


@dataclass(frozen=True, eq=True)
class TruncNormal(Distribution):
    mean_: float
    std_: float
    low: float
    high: float
    name = "truncnormal"

    @property
    def support(self):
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
        return _truncnormal_moments(self.mean_, self.std_, self.low, self.high, p)[0]

    def _rule(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Gauss-Legendre nodes on the support (clipped at 12 std) weighted by the density."""
        lo = max(self.low, self.mean_ - 12 * self.std_)
        hi = min(self.high, self.mean_ + 12 * self.std_)
        x, w = _legendre(n)
        nodes = 0.5 * (hi - lo) * x + 0.5 * (hi + lo)
        weights = w * np.exp(-0.5 * ((nodes - self.mean_) / self.std_) ** 2)
        return nodes, weights / weights.sum()

    def _central(self, p: int) -> float:
        return _truncnormal_moments(self.mean_, self.std_, self.low, self.high, p)[1]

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


@functools.lru_cache(maxsize=4096)
def _beta_raw(a: float, b: float, low: float, high: float, p: int) -> float:
    from fractions import Fraction

    fa, fb = Fraction(a), Fraction(b)
    return exact_shifted_moment(p, low, Fraction(high) - Fraction(low), lambda r: (fa + r) / (fa + fb + r))


@functools.lru_cache(maxsize=4096)
def _truncnormal_moments(mean: float, std: float, low: float, high: float, p: int) -> tuple[float, float]:
    """(E[w^p], E[(w - E[w])^p]) of a truncated normal, each rounded once from 40 digits: the
    standard moments' recurrence m_j = (j-1) m_{j-2} - [b^(j-1) phi(b) - a^(j-1) phi(a)] / Z
    and both binomial sums cancel in floating point (2.7 times the stated accuracy at E[w^12]
    on [-0.5, 2]; a Gauss rule of 128 nodes, 3.4 times)."""
    import mpmath as mp

    with mp.workdps(40):
        m, s = mp.mpf(mean), mp.mpf(std)
        alpha, beta = (mp.mpf(low) - m) / s, (mp.mpf(high) - m) / s
        mass = mp.ncdf(beta) - mp.ncdf(alpha)

        def edge(z, j):
            return 0 if mp.isinf(z) else z ** (j - 1) * mp.npdf(z)

        base = [mp.mpf(1)]
        for j in range(1, max(p, 1) + 1):
            base.append((j - 1) * (base[j - 2] if j >= 2 else 0) - (edge(beta, j) - edge(alpha, j)) / mass)
        raw = mp.fsum(math.comb(p, j) * m ** (p - j) * s**j * base[j] for j in range(p + 1))
        centre = base[1]
        central = s**p * mp.fsum(math.comb(p, j) * (-centre) ** (p - j) * base[j] for j in range(p + 1))
        return float(raw), float(central)
