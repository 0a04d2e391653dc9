"""Every noise moment the compiler uses, against 30-digit quadrature (mpmath).

The compiler asks for E[w^p cos(lam w)] and E[w^p sin(lam w)] (through mixed_moment) and,
for centred coordinates, central moments E[(w - E w)^p]. Accuracy is relative to
E[|w|^p] (the scale the moment system works at), aim 1e-10."""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest

from riskplan.distributions import (
    Beta,
    Constant,
    Exponential,
    Gamma,
    Laplace,
    LogNormal,
    Normal,
    TruncNormal,
    Uniform,
    trig_moment,
)

mp.mp.dps = 20
TOLERANCE = 1e-10

CASES = [
    Uniform(-0.1, 0.1), Uniform(2.0, 5.0), Normal(0.0, 1.0), Normal(0.5, 0.1), Beta(9.0, 0.5),
    Beta(0.02, 0.08), Beta(2.0, 5.0, -1.0, 3.0), Gamma(2.0, 0.5), Gamma(0.5, 1.0, -0.2), Exponential(0.3),
    Laplace(0.0, 0.0625), Laplace(0.2, 0.5), TruncNormal(0.0, 1.0, -0.5, 2.0), TruncNormal(0.1, 0.05, 0.0, 1.0),
    LogNormal(0.0, 0.3), LogNormal(0.0, 1.0), LogNormal(0.0, 1.5), LogNormal(-1.0, 0.05),
]


def _density(d):
    """(pdf as an mpmath function, integration breakpoints)."""
    if isinstance(d, Uniform):
        return (lambda x: 1 / mp.mpf(d.high - d.low)), [d.low, d.high]
    if isinstance(d, Normal):
        return (lambda x: mp.npdf(x, d.mean_, d.std_)), [d.mean_ - 20 * d.std_, d.mean_, d.mean_ + 20 * d.std_]
    if isinstance(d, Beta):
        width = d.high - d.low
        return ((lambda x: ((x - d.low) / width) ** (d.a - 1) * ((d.high - x) / width) ** (d.b - 1)
                 / (mp.beta(d.a, d.b) * width)), [d.low, d.low + width / 2, d.high])
    if isinstance(d, Gamma):  # and Exponential
        return ((lambda x: (x - d.loc) ** (d.shape - 1) * mp.exp(-(x - d.loc) / d.scale)
                 / (mp.gamma(d.shape) * mp.mpf(d.scale) ** d.shape)), _gamma_breaks(d))
    if isinstance(d, Laplace):
        return ((lambda x: mp.exp(-abs(x - d.loc) / d.scale) / (2 * d.scale)),
                [d.loc - 60 * d.scale, d.loc, d.loc + 60 * d.scale])
    if isinstance(d, TruncNormal):
        mass = mp.ncdf(d.high, d.mean_, d.std_) - mp.ncdf(d.low, d.mean_, d.std_)
        return (lambda x: mp.npdf(x, d.mean_, d.std_) / mass), [d.low, d.high]
    raise TypeError(d)


def _gamma_breaks(d):
    mean, sd = d.shape * d.scale, math.sqrt(d.shape) * d.scale
    inner = [d.loc + max(mean - 30 * sd, 0.0), d.loc + mean, d.loc + mean + 30 * sd + 60 * d.scale]
    return sorted({d.loc, *inner})


def _points(breaks, lam):
    """Subintervals short enough for the oscillation of exp(i lam x)."""
    out = []
    for a, b in zip(breaks[:-1], breaks[1:]):
        pieces = max(1, int(abs(lam) * (b - a) / 3) + 1)
        out += [a + (b - a) * i / pieces for i in range(pieces)]
    return out + [breaks[-1]]


def _reference_mixed(d, p, lam):
    if isinstance(d, LogNormal):
        # in y = log w on the contour Im y = pi/2 (exact; mpmath's precision absorbs the growth
        # of the Gaussian there), or on the real line where the spread is small
        if d.sigma < 0.2:
            f = lambda y: mp.exp(p * y + 1j * lam * mp.exp(y)) * mp.npdf(y, d.mu, d.sigma)  # noqa: E731
            return mp.quad(f, _points([d.mu - 14 * d.sigma, d.mu + 14 * d.sigma], lam * math.exp(d.mu + 14 * d.sigma)))
        phi = mp.pi / 2 * (1 if lam > 0 else -1)
        f = lambda y: mp.exp(p * (y + 1j * phi) + 1j * lam * mp.exp(y + 1j * phi)  # noqa: E731
                             - (y + 1j * phi - d.mu) ** 2 / (2 * d.sigma**2)) / (d.sigma * mp.sqrt(2 * mp.pi))
        c = d.mu + p * d.sigma**2
        return mp.quad(f, mp.linspace(c - 30 * d.sigma, c + 30 * d.sigma, 60))
    if isinstance(d, Beta):
        return _beta_series(d, p, lam)
    pdf, breaks = _density(d)
    return mp.quad(lambda x: x**p * mp.expj(lam * x) * pdf(x), _points(breaks, lam))


def _beta_moment(d, m):
    """E[U^m] of the standard beta, exactly (rising factorials)."""
    return mp.rf(d.a, m) / mp.rf(d.a + d.b, m)


def _beta_series(d, p, lam):
    """E[w^p e^{i lam w}], w = low + width U, by the exponential series in U (the density's
    endpoint singularities defeat quadrature: Beta(0.02, 0.08) has x^-0.98)."""
    width = mp.mpf(d.high - d.low)
    total = mp.mpc(0)
    for j in range(p + 1):
        inner = mp.nsum(lambda n: (1j * lam * width) ** n / mp.factorial(n) * _beta_moment(d, int(n) + j),
                        [0, mp.inf])
        total += mp.binomial(p, j) * mp.mpf(d.low) ** (p - j) * width**j * inner
    return total * mp.expj(lam * d.low)


def _scale(d, p):
    if isinstance(d, LogNormal):
        return math.exp(p * d.mu + 0.5 * (p * d.sigma) ** 2)
    if isinstance(d, Beta):
        width = mp.mpf(d.high - d.low)
        return float(mp.quad(lambda u: abs(d.low + width * u) ** p * u ** (d.a - 1) * (1 - u) ** (d.b - 1),
                             [0, 0.5, 1]) / mp.beta(d.a, d.b)) if d.low < 0 else float(
            sum(mp.binomial(p, j) * mp.mpf(d.low) ** (p - j) * width**j * _beta_moment(d, j) for j in range(p + 1)))
    pdf, breaks = _density(d)
    return float(mp.quad(lambda x: abs(x) ** p * pdf(x), breaks))


@pytest.mark.parametrize("dist", CASES, ids=lambda d: d.describe())
def test_trigonometric_moments_match_quadrature(dist):
    for p, lam in ((0, 1.0), (1, 1.0), (2, 2.5), (4, 1.0), (6, 5.0), (10, 10.0), (3, -2.0)):
        value = dist.mixed_moment(p, lam)
        reference = complex(_reference_mixed(dist, p, lam))
        assert abs(value - reference) <= TOLERANCE * _scale(dist, p), (p, lam, value, reference)


def test_lognormal_cosine_matches_the_published_value():
    """The issue's measurement: E[cos w] for lognormal(0, 1.5) is 0.3685823 (was 0.3612)."""
    assert trig_moment(LogNormal(0.0, 1.5), 0, [(1.0, 1, 0)]) == pytest.approx(0.3685823, abs=1e-7)
    assert trig_moment(LogNormal(0.0, 1.0), 0, [(5.0, 1, 0)]) == pytest.approx(-0.0863, abs=1e-4)


@pytest.mark.parametrize("dist", CASES + [Uniform(29999.95, 30000.05), Normal(1e4, 0.01), Gamma(400.0, 0.01)],
                         ids=lambda d: d.describe())
def test_central_moments_match_quadrature(dist):
    if isinstance(dist, LogNormal):
        m = mp.e ** (dist.mu + dist.sigma**2 / 2)
        reference = {p: mp.quad(lambda z: (mp.e ** (dist.mu + dist.sigma * z) - m) ** p * mp.npdf(z),
                                [-mp.inf, 0, mp.inf]) for p in range(2, 9)}
    elif isinstance(dist, Beta):
        width = mp.mpf(dist.high - dist.low)
        mean_u = mp.mpf(dist.a) / (dist.a + dist.b)
        reference = {p: width**p * sum(mp.binomial(p, j) * (-mean_u) ** (p - j) * _beta_moment(dist, j)
                                       for j in range(p + 1)) for p in range(2, 9)}
    else:
        pdf, breaks = _density(dist)
        mean = mp.quad(lambda x: x * pdf(x), breaks)
        reference = {p: mp.quad(lambda x: (x - mean) ** p * pdf(x), breaks) for p in range(2, 9)}
    for p, ref in reference.items():
        scale = max(float(mp.sqrt(reference[2])) ** p, abs(float(ref)))
        assert abs(dist.central_moment(p) - float(ref)) <= 1e-10 * scale, (p, dist.central_moment(p), ref)
    assert Constant(3.0).central_moment(4) == 0.0


def test_centring_far_away_keeps_every_digit():
    """x ~ uniform(30000 +- 0.05): raw moments cancel catastrophically, central ones do not."""
    d = Uniform(29999.95, 30000.05)
    raw_variance = d.raw_moment(2) - d.raw_moment(1) ** 2
    # the raw route loses it: each raw moment is right to its last bit (9e8 to 1e-7), their
    # difference (8.3e-4) only to 1e-4 of itself
    assert abs(raw_variance / (0.1**2 / 12) - 1) > 1e-5
    assert d.central_moment(2) == pytest.approx(0.1**2 / 12, rel=1e-9)
    assert np.isclose(d.mean, 30000.0, rtol=0, atol=1e-11)


@pytest.mark.parametrize("dist", [LogNormal(0.0, 0.3), LogNormal(-4.0, 0.8), LogNormal(0.0, 1.5), LogNormal(2.0, 2.0)])
def test_lognormal_raw_moments_are_within_their_stated_accuracy(dist):
    """exp(p mu + p^2 sigma^2 / 2) is accurate to the rounding of its argument: the accuracy
    the compiler states for it grows with that argument, and covers the error (30 digits)."""
    for p in range(1, 17):
        exact = mp.exp(p * mp.mpf(dist.mu) + mp.mpf(p) ** 2 * mp.mpf(dist.sigma) ** 2 / 2)
        error = abs((mp.mpf(dist.raw_moment(p)) - exact) / exact)
        assert error <= dist.moment_accuracy(p, trigonometric=False), (p, float(error))
    assert dist.moment_accuracy(3, trigonometric=True) == pytest.approx(1e-10)


def test_a_lognormal_noise_outside_sin_and_cos_keeps_the_usual_accuracy():
    """The compiler's stated accuracy of the noise moments in the transition: a lognormal gust
    added to a velocity uses only its raw moments (closed form, 1e-14); inside sin/cos its
    moments come from a contour integral (1e-10), and then every coefficient carries that."""
    from conftest import ASSETS

    from riskplan.compile import compile_problem
    from riskplan.spec import load_problem, problem_from_text

    gusty = compile_problem(load_problem(ASSETS / "moments" / "gusty_posts.yaml"))
    assert gusty.moment_accuracy == pytest.approx(1e-14)
    turning = problem_from_text(
        "name: t\nhorizon: {steps: 3, dt: 0.1}\nstates: [x, th]\ncontrols: {u: {low: -1, high: 1}}\n"
        "noise: {g: {dist: lognormal, mu: -3, sigma: 0.5}}\n"
        "dynamics: {x: x + dt*cos(th), th: th + dt*u + g}\n"
        "initial: {x: {dist: normal, mean: 0, std: 0.1}, th: {dist: normal, mean: 0, std: 0.1}}\n"
        "risk: 0.1\nobstacles:\n  - {name: wall, p: 2 - x}\n")
    assert compile_problem(turning).moment_accuracy == pytest.approx(1e-10)
