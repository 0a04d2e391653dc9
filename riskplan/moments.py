"""Numerical machinery behind the distributions' exact moments: shifted and central moments
from standardized ones, Gauss rules matched to densities, the lognormal's trigonometric
moments on a rotated contour, and polynomial-trigonometric moments from mixed ones.
Nothing here samples to compute a moment."""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache
from typing import Any

import numpy as np


def _shifted_moment(p: int, loc: float, scale: float, base: Sequence[float]) -> float:
    """E[(loc + scale*Z)^p] from the raw moments ``base[j] = E[Z^j]``."""
    return float(sum(math.comb(p, j) * loc ** (p - j) * scale**j * base[j] for j in range(p + 1)))


def _shifted_mixed(p: int, lam: float, loc: float, scale: float, base_mixed) -> complex:
    """E[(loc + scale Z)^p e^{i lam (loc + scale Z)}] from E[Z^j e^{i beta Z}], beta = lam*scale."""
    beta = lam * scale
    total = sum(
        math.comb(p, j) * loc ** (p - j) * scale**j * base_mixed(j, beta) for j in range(p + 1)
    )
    return complex(np.exp(1j * lam * loc) * total)


def _from_cumulants(p: int, cumulant) -> float:
    """Central moment p from cumulants kappa_2..kappa_p: mu_n = sum_{i>=2} C(n-1, i-1)
    kappa_i mu_{n-i} (no cancellation when the cumulants are non-negative)."""
    mu = [1.0, 0.0]
    for n in range(2, p + 1):
        mu.append(sum(math.comb(n - 1, i - 1) * cumulant(i) * mu[n - i] for i in range(2, n + 1)))
    return float(mu[p])


def _quadrature_mixed(nodes: np.ndarray, weights: np.ndarray, p: int, lam: float) -> complex:
    return complex(np.sum(weights * nodes**p * np.exp(1j * lam * nodes)))


def _nodes_needed(p: int, lam: float, width: float) -> int:
    # exact for the polynomial part (degree p); the exponential is entire, so Gauss rules
    # converge spectrally once the nodes resolve its oscillation over the support
    return int(48 + p + 2 * math.ceil(abs(lam) * width))


@lru_cache(maxsize=64)
def _legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return x, w / 2.0


@lru_cache(maxsize=64)
def _jacobi(n: int, alpha: float, beta: float) -> tuple[np.ndarray, np.ndarray]:
    from scipy.special import roots_jacobi

    x, w = roots_jacobi(n, alpha, beta)
    return x, w / w.sum()


@lru_cache(maxsize=16)
def _hermite(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.hermite_e.hermegauss(n)
    return x, w / w.sum()


#: relative accuracy (against E[|w|^p]) that the lognormal trigonometric moments must reach
LOGNORMAL_TOLERANCE = 1e-10


class MomentAccuracyError(ArithmeticError):
    """A trigonometric moment cannot be computed to the stated accuracy."""


@lru_cache(maxsize=4096)
def _lognormal_mixed(mu: float, sigma: float, p: int, lam: float) -> complex:
    """E[w^p e^{i lam w}] for log w ~ N(mu, sigma^2), on a rotated contour.

    In y = log w the integrand e^{p y} exp(i lam e^y) N(y; mu, sigma) is entire, so the path
    may move to Im y = phi (the sign of lam): there exp(i lam e^{y + i phi}) decays like
    exp(-|lam| e^y sin|phi|) instead of oscillating ever faster (on the real line a Gauss
    rule cannot resolve it: E[cos w] for lognormal(0, 1.5) came out 0.3612 against 0.3686).
    The Gaussian grows by exp(phi^2 / (2 sigma^2)) on the new path, so phi is capped where
    that growth would cost accuracy."""
    amplification_cap = 1e4
    phi = min(math.pi / 2, sigma * math.sqrt(2 * math.log(amplification_cap))) * (1.0 if lam > 0 else -1.0)
    centre = mu + p * sigma**2
    lo, hi = centre - 16 * sigma, centre + 16 * sigma
    panels, order = 400, 16
    x, w = _legendre(order)
    edges = np.linspace(lo, hi, panels + 1)
    half = 0.5 * (edges[1:] - edges[:-1])
    y = (edges[:-1, None] + half[:, None] * (x[None, :] + 1.0)).ravel()
    weights = (half[:, None] * 2.0 * w[None, :]).ravel()  # _legendre's weights sum to 1 on [-1, 1]
    z = y + 1j * phi
    log_terms = p * z + 1j * lam * np.exp(z) - (z - mu) ** 2 / (2 * sigma**2)
    terms = weights * np.exp(log_terms) / (sigma * math.sqrt(2 * math.pi))
    value = complex(np.sum(terms))
    scale = math.exp(p * mu + 0.5 * (p * sigma) ** 2)  # E[|w|^p]
    rounding = 1e-15 * float(np.sum(np.abs(terms))) + 1e-15 * scale
    if rounding > LOGNORMAL_TOLERANCE * scale:
        raise MomentAccuracyError(
            f"E[w^{p} exp(i {lam:g} w)] of lognormal(mu={mu:g}, sigma={sigma:g}) cannot be computed "
            f"to {LOGNORMAL_TOLERANCE:g} relative accuracy")
    return value


#: relative accuracy (against E[|w|^p]) stated for the Student-t trigonometric moments:
#: 40x the largest error measured against the characteristic function in closed form
#: (2.4e-13 over df 2.2 to 1000, powers below min(df, 12), frequencies 1e-4 to 30)
STUDENT_TOLERANCE = 1e-11


class MomentUndefined(ArithmeticError):
    """A moment the moment system needs is infinite for this distribution (heavy tails)."""

    def __init__(self, dist: Any, power: int):
        self.dist, self.power = dist, power
        super().__init__(f"E[|w|^{power}] of {dist.describe()} is infinite")


def student_absolute_moment(df: float, p: int) -> float:
    """E[|T|^p] of the standard Student t with ``df`` degrees of freedom (p < df)."""
    return math.exp(0.5 * p * math.log(df) + math.lgamma(0.5 * (p + 1)) + math.lgamma(0.5 * (df - p))
                    - 0.5 * math.log(math.pi) - math.lgamma(0.5 * df))


@lru_cache(maxsize=4096)
def _student_mixed(df: float, j: int, beta: float) -> complex:
    """E[T^j e^{i beta T}] of the standard Student t (j < df), from T = Z sqrt(df / V) with
    Z standard normal and V chi-square with df degrees of freedom, independent: given V the
    moment is the normal's, i^j s^j He_j(beta s) e^{-(beta s)^2 / 2} with s = sqrt(df / V), and
    the expectation over V is a smooth integral in y = log V (composite Gauss-Legendre). On
    the real line the density's algebraic tails defeat quadrature (scipy's QAWF: 1e-6 near
    j = df - 1); here the integrand decays like e^{-e^y / 2} on the right and like
    e^{y (df - j) / 2} e^{-beta^2 df e^{-y} / 2} on the left, cut where either is below 1e-17."""
    x, w = _legendre(16)
    hi = math.log(df + 40.0 * math.sqrt(2.0 * df) + 80.0)
    lo = max(-80.0 / (df - j), math.log(beta * beta * df / 80.0) if beta else -math.inf)
    width = min(0.25, math.sqrt(2.0 / df))
    panels = max(1, int(math.ceil((hi - lo) / width)))
    edges = np.linspace(lo, hi, panels + 1)
    half = 0.5 * np.diff(edges)
    y = (edges[:-1, None] + half[:, None] * (x[None, :] + 1.0)).ravel()
    weights = (half[:, None] * 2.0 * w[None, :]).ravel()   # _legendre's weights sum to 1 on [-1, 1]
    v = np.exp(y)
    density = np.exp(0.5 * df * y - 0.5 * v - 0.5 * df * math.log(2.0) - math.lgamma(0.5 * df))
    s = np.sqrt(df / v)
    coef = np.zeros(j + 1)
    coef[j] = 1.0
    terms = weights * density * s**j * np.polynomial.hermite_e.hermeval(beta * s, coef) * np.exp(-0.5 * (beta * s) ** 2)
    scale = student_absolute_moment(df, j)
    rounding = 1e-15 * float(np.sum(np.abs(terms))) + 1e-15 * scale
    if rounding > STUDENT_TOLERANCE * scale:
        raise MomentAccuracyError(
            f"E[T^{j} exp(i {beta:g} T)] of student_t(df={df:g}) cannot be computed to "
            f"{STUDENT_TOLERANCE:g} relative accuracy")
    return complex((1j**j) * float(np.sum(terms)))


# --- polynomial-trigonometric moments ----------------------------------------------------


def trig_moment(dist: Any, power: int, trig: Sequence[tuple[float, int, int]]) -> float:
    """E[w^power * prod_f cos(f w)^a sin(f w)^b] for ``trig`` = [(f, a, b), ...].

    cos(f w) = (e^{ifw} + e^{-ifw})/2 and sin(f w) = (e^{ifw} - e^{-ifw})/(2i); the product
    is a sum of c_lam e^{i lam w}, and each term is a mixed moment of the distribution.
    """
    terms: dict[float, complex] = {0.0: 1.0 + 0j}
    for freq, a, b in trig:
        for _ in range(a):
            terms = _times_exponentials(terms, freq, 0.5, 0.5)
        for _ in range(b):
            terms = _times_exponentials(terms, freq, -0.5j, 0.5j)
    total = 0j
    for lam, coef in terms.items():
        if coef != 0:
            total += coef * dist.mixed_moment(power, lam)
    return float(total.real)


def _times_exponentials(terms: dict[float, complex], freq: float, plus: complex,
                        minus: complex) -> dict[float, complex]:
    out: dict[float, complex] = {}
    for lam, coef in terms.items():
        for shift, factor in ((freq, plus), (-freq, minus)):
            key = round(lam + shift, 12) + 0.0
            out[key] = out.get(key, 0j) + coef * factor
    return out
