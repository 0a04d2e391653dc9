"""Every distribution of the registry: closed-form moments and exact trigonometric
moments against numerical integration and against sampling (fixed seeds)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, stats

from riskplan import distributions as d

pytestmark = pytest.mark.filterwarnings("ignore::scipy.integrate.IntegrationWarning")

class _MixtureReference:
    """A mixture of scipy distributions, as much of scipy's interface as the tests use."""

    def __init__(self, weights, parts):
        self.weights, self.parts = weights, parts

    def support(self):
        ends = [p.support() for p in self.parts]
        return min(a for a, _ in ends), max(b for _, b in ends)

    def pdf(self, x):
        return sum(w * p.pdf(x) for w, p in zip(self.weights, self.parts))

    def mean(self):
        return sum(w * p.mean() for w, p in zip(self.weights, self.parts))


CASES = [
    (d.Uniform(-0.1, 0.2), stats.uniform(-0.1, 0.3)),
    (d.Normal(0.3, 0.5), stats.norm(0.3, 0.5)),
    (d.Beta(9, 0.5), stats.beta(9, 0.5)),
    (d.Beta(1, 3, -1, 2), stats.beta(1, 3, loc=-1, scale=3)),
    (d.Gamma(2.5, 0.3, 0.1), stats.gamma(2.5, loc=0.1, scale=0.3)),
    (d.Exponential(0.5, 0.2), stats.expon(loc=0.2, scale=0.5)),
    (d.Laplace(0.2, 0.3), stats.laplace(0.2, 0.3)),
    (d.TruncNormal(0.0, 1.0, -0.5, 2.0), stats.truncnorm(-0.5, 2.0)),
    (d.LogNormal(0.1, 0.3), stats.lognorm(0.3, scale=math.exp(0.1))),
    (d.StudentT(9.0, 0.1, 0.4), stats.t(9.0, 0.1, 0.4)),
    (d.Mixture((0.3, 0.7), (d.Normal(-1.0, 0.3), d.Laplace(0.8, 0.2))),
     _MixtureReference((0.3, 0.7), (stats.norm(-1.0, 0.3), stats.laplace(0.8, 0.2)))),
    (d.Mixture((0.5, 0.5), (d.Uniform(-0.4, -0.2), d.Beta(2, 3, 0.1, 0.5))),
     _MixtureReference((0.5, 0.5), (stats.uniform(-0.4, 0.2), stats.beta(2, 3, loc=0.1, scale=0.4)))),
]
IDS = [c[0].describe() for c in CASES]


def _integral(ref, fn):
    lo, hi = ref.support()
    pdf = ref.pdf
    total = 0.0
    # split at the mean to help quad with peaked densities
    mid = ref.mean()
    for a, b in ((lo, mid), (mid, hi)):
        value, _ = integrate.quad(lambda x: fn(x) * pdf(x), a, b, limit=400, epsabs=1e-14, epsrel=1e-12)
        total += value
    return total


@pytest.mark.parametrize("dist,ref", CASES, ids=IDS)
def test_raw_moments_match_integration(dist, ref):
    for p in range(0, 7):
        assert dist.raw_moment(p) == pytest.approx(_integral(ref, lambda x: x**p), rel=1e-9, abs=1e-12)


@pytest.mark.parametrize("dist,ref", CASES, ids=IDS)
def test_mixed_moments_match_integration(dist, ref):
    for p in (0, 1, 2, 4):
        for lam in (0.1, 1.0, 2.5):
            value = dist.mixed_moment(p, lam)
            re = _integral(ref, lambda x: x**p * math.cos(lam * x))
            im = _integral(ref, lambda x: x**p * math.sin(lam * x))
            assert abs(value - complex(re, im)) < 1e-9, (p, lam)


@pytest.mark.parametrize("dist,ref", CASES + [(d.Constant(0.7), None)], ids=IDS + ["constant"])
def test_trigonometric_moments_match_sampling(dist, ref):
    """E[w^p cos^a(f w) sin^b(f w)] for the forms the compiler uses, against 400k samples:
    within 5 standard errors (Bonferroni over the 12 comparisons of each distribution)."""
    rng = np.random.default_rng(2024)
    w = dist.sample(rng, 400_000)
    forms = [(0, [(1.0, 1, 0)]), (0, [(1.0, 0, 1)]), (0, [(1.0, 2, 0)]), (0, [(1.0, 1, 1)]),
             (0, [(1.0, 0, 2)]), (1, [(1.0, 1, 0)]), (1, [(1.0, 0, 1)]), (2, [(1.0, 1, 1)]),
             (0, [(0.1, 3, 0)]), (1, [(0.1, 1, 2)]), (3, []), (0, [(2.0, 1, 0), (1.0, 0, 1)])]
    for power, trig in forms:
        sample = w**power
        for f, a, b in trig:
            sample = sample * np.cos(f * w) ** a * np.sin(f * w) ** b
        exact = d.trig_moment(dist, power, trig)
        se = sample.std() / math.sqrt(len(sample))
        assert abs(sample.mean() - exact) <= 5 * se + 1e-12, (power, trig, exact, sample.mean())


def test_normal_trig_moment_closed_form():
    # E[cos w] = exp(-sigma^2/2) for zero mean
    assert d.trig_moment(d.Normal(0.0, 0.7), 0, [(1.0, 1, 0)]) == pytest.approx(math.exp(-0.49 / 2), abs=1e-15)


def test_beta_uses_jacobi_quadrature_exactly():
    """Gauss-Jacobi is exact for polynomials against the beta weight: E[w^p] via the
    mixed-moment path at a tiny frequency agrees with the closed form."""
    beta = d.Beta(9, 0.5)
    for p in range(8):
        assert beta._mixed(p, 1e-9).real == pytest.approx(beta.raw_moment(p), abs=1e-13)


def test_samplers_match_means():
    rng = np.random.default_rng(7)
    for dist, _ in CASES:
        x = dist.sample(rng, 200_000)
        assert abs(x.mean() - dist.mean) < 5 * dist.std / math.sqrt(len(x))
