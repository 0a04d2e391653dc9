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


def exact_shifted_moment(p: int, loc: float, scale: Any, ratio) -> float:
    """E[(loc + scale Z)^p] in rational arithmetic, rounded once: ``ratio(r)`` is the exact
    E[Z^(r+1)] / E[Z^r] as a Fraction (the floats are exact binary fractions). Where loc and
    scale Z differ in sign the binomial sum cancels (a beta on [-0.05, 0.1]: 3e-13 of
    E[|w|^12] in floating point); fractions do not."""
    from fractions import Fraction

    lo, sc = Fraction(loc), Fraction(scale)
    total, base = Fraction(0), Fraction(1)
    for k in range(p + 1):
        total += math.comb(p, k) * lo ** (p - k) * sc**k * base
        base *= ratio(k)
    return float(total)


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


# --- small trigonometric moments without cancellation ------------------------------------

#: the most powers of w - E[w] a series moment sums (beyond the polynomial's own degree)
SERIES_TERMS = 80
UNIT = 2.0**-53


def trig_moment_with_error(dist: Any, power: int, trig: Sequence[tuple[float, int, int]]) -> tuple[float, float]:
    """E[w^power prod_f cos(f w)^a sin(f w)^b] and a bound on its absolute error.

    The sum of exponentials of :func:`trig_moment` is accurate against E[|w|^power] (the
    distribution's stated accuracy), not against the moment: where f w is small, E[sin(f w)^8]
    is a sum of O(1) terms that cancel to 1e-24 (measured: uniform noise of half-width 0.1 at
    f = 0.015, 3e7 times the moment). Where the distribution's central moments allow, the
    moment is also summed as the power series of the integrand about the mean; of the two, the
    one with the smaller error bound is returned."""
    trigonometric = any(a or b for _, a, b in trig)
    error = dist.moment_accuracy(power, trigonometric) * absolute_moment_bound(dist, power)
    # a raw moment in closed form: nothing cancels that a series would save
    series = _series_moment(dist, power, trig) if trigonometric else None
    if series is not None and series[1] < error:
        return series
    return trig_moment(dist, power, trig), error


def absolute_moment_bound(dist: Any, p: int) -> float:
    """An upper bound on E[|w|^p]: E[w^p] for even p or w >= 0, else sqrt(E[w^(p-1)] E[w^(p+1)])
    (Cauchy-Schwarz); a Student t's by Minkowski from its own absolute moment, a mixture's
    as the weighted sum of its components'."""
    limit = dist.moment_limit
    if limit is not None and p >= limit:
        raise MomentUndefined(dist, p)
    components = getattr(dist, "components", None)
    if components is not None:
        return float(sum(w * absolute_moment_bound(c, p) for w, c in zip(dist.weights, components)))
    if getattr(dist, "df", None) is not None:   # Student t: E[|T|^(p+1)] may be infinite
        return (abs(dist.loc) + dist.scale * student_absolute_moment(float(dist.df), p) ** (1.0 / p)) ** p if p else 1.0
    if p % 2 == 0 or dist.support[0] >= 0:
        return abs(dist.raw_moment(p))
    return math.sqrt(abs(dist.raw_moment(p - 1)) * abs(dist.raw_moment(p + 1)))


def _taylor(freq: float, cos_phase: float, sin_phase: float, terms: int) -> tuple[np.ndarray, np.ndarray]:
    """Coefficients in e of cos(phase + freq e), and bounds on their rounding errors: the n-th
    derivative cycles through cos, -sin, -cos, sin of the phase (exact zeros where the phase
    is 0), times freq^n / n! by a recurrence of n roundings."""
    cycle = np.array([cos_phase, -sin_phase, -cos_phase, sin_phase])
    powers = np.ones(terms)
    for n in range(1, terms):
        powers[n] = powers[n - 1] * freq / n
    coefs = cycle[np.arange(terms) % 4] * powers
    exact_phase = cos_phase in (0.0, 1.0, -1.0) and sin_phase in (0.0, 1.0, -1.0)
    errors = np.abs(coefs) * (np.arange(terms) + (0.0 if exact_phase else 2.0)) * 1.01 * UNIT
    return coefs, errors


@lru_cache(maxsize=1024)
def _factor_power(freq: float, cos_phase: float, sin_phase: float, count: int,
                  size: int) -> tuple[np.ndarray, np.ndarray]:
    """cos(phase + freq e)^count as a series in e, with its error bounds (shared by every
    moment with that factor)."""
    if count == 0:
        one = np.zeros(size)
        one[0] = 1.0
        return one, np.zeros(size)
    factor, factor_err = _taylor(freq, cos_phase, sin_phase, size)
    g, g_err = factor, factor_err
    for _ in range(count - 1):
        g, g_err = _times(g, g_err, factor, factor_err, size)
    return g, g_err


def _times(g: np.ndarray, g_err: np.ndarray, h: np.ndarray, h_err: np.ndarray,
           size: int) -> tuple[np.ndarray, np.ndarray]:
    """The truncated product of two series with a running bound on its error: the factors'
    errors carried, and each coefficient's products and sums rounded (n + 1 terms)."""
    product = np.convolve(g, h)[:size]
    magnitude = np.convolve(np.abs(g), np.abs(h))[:size]
    carried = (np.convolve(np.abs(g), h_err) + np.convolve(g_err, np.abs(h)) + np.convolve(g_err, h_err))[:size]
    return product, carried + (np.arange(size) + 1.0) * 1.01 * UNIT * magnitude


def _series_moment(dist: Any, power: int, trig: Sequence[tuple[float, int, int]]) -> tuple[float, float] | None:
    """The moment as sum_n g_n E[e^n], e = w - E[w], g the Taylor coefficients of the
    integrand about the mean, with its error bound (each g_n's rounding, carried through the
    products, and each central moment's stated accuracy); None where the central moments run
    out (heavy tails) or the terms do not fall below 1e-17 of their sum within SERIES_TERMS
    powers."""
    for extra in (SERIES_TERMS // 3, SERIES_TERMS):   # most series end within the first few dozen powers
        out = _series_sum(dist, power, trig, power + extra + 1)
        if out is not None or extra == SERIES_TERMS:
            return out
    return None


def _series_sum(dist: Any, power: int, trig: Sequence[tuple[float, int, int]], size: int) -> tuple[float, float] | None:
    mu = float(dist.mean)
    g, g_err = np.zeros(size), np.zeros(size)
    for j in range(power + 1):   # (mu + e)^power
        g[j] = math.comb(power, j) * mu ** (power - j)
        g_err[j] = abs(g[j]) * (power - j + 1) * 1.01 * UNIT if mu else 0.0
    for f, a, b in trig:
        c, s = math.cos(f * mu), math.sin(f * mu)
        for (cos_phase, sin_phase), count in (((c, s), a), ((s, -c), b)):   # sin x = cos(x - pi/2)
            if count:
                factor, factor_err = _factor_power(f, cos_phase, sin_phase, count, size)
                g, g_err = _times(g, g_err, factor, factor_err, size)
    nonzero = np.flatnonzero((g != 0.0) | (g_err != 0.0))
    # a polynomial integrand (no cos/sin factor) ends at its degree; a series is only cut
    last = int(nonzero[-1]) if len(nonzero) and not any(a or b for _, a, b in trig) else -1
    total, magnitude, error, tail, count = 0.0, 0.0, 0.0, math.inf, 0
    for n in nonzero.tolist():
        try:
            central = dist.central_moment(n)
            bound = (abs(central) if n % 2 == 0
                     else math.sqrt(abs(dist.central_moment(n - 1) * dist.central_moment(n + 1))))
        except ArithmeticError:
            return None
        term = abs(g[n]) * bound
        total += g[n] * central
        magnitude += term
        count += 1
        error += term * dist.central_accuracy(n) + g_err[n] * bound * (1 + dist.central_accuracy(n))
        if n == last:
            return total, error + count * 1.01 * UNIT * magnitude
        if n > power + 8 and term < 1e-17 * magnitude and tail < 1e-17 * magnitude:
            return total, error + count * 1.01 * UNIT * magnitude + 4.0 * term
        tail = term
    return None
