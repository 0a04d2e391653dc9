"""Clopper-Pearson limits from the binomial tails, against scipy's beta quantiles and, where
scipy's lose their digits, against the tails summed in 40-digit arithmetic."""

from __future__ import annotations

import math

import mpmath
import pytest
from scipy.special import betaincinv, ndtri

from riskplan.verify.binomial import CONFIDENCE, clopper_pearson, resolution, samples_needed

A = (1 - CONFIDENCE) / 2


def _cases(n: int) -> list[int]:
    return sorted({x for x in (0, 1, 2, 3, 10, 100, 1000, 22_000, n // 3, n // 2, n - 100, n - 3, n - 1, n)
                   if 0 <= x <= n})


@pytest.mark.parametrize("n", [1, 2, 10, 1000, 65_536, 1_000_000, 4_000_000, 100_000_000])
def test_the_limits_are_the_beta_quantiles(n):
    for x in _cases(n):
        lower, upper = clopper_pearson(x, n)
        want_lower = 0.0 if x == 0 else float(betaincinv(x, n - x + 1, A))
        want_upper = 1.0 if x == n else float(betaincinv(x + 1, n - x, 1 - A))
        assert lower == pytest.approx(want_lower, rel=1e-9, abs=0), (x, n)
        assert upper == pytest.approx(want_upper, rel=1e-9, abs=0), (x, n)
        assert lower <= x / n <= upper


@pytest.mark.parametrize("x", [1, 3, 1000])
def test_at_a_billion_samples_the_tails_at_the_limits_are_alpha_over_two(x):
    """scipy's betaincinv(1000, 10^9 - 999, 0.0005) is 1.9e-6, above x/n: the tail there is 1."""
    n = 10**9
    lower, upper = clopper_pearson(x, n)
    mpmath.mp.dps = 40

    def at_most(k: int, p: float):
        p = mpmath.mpf(p)
        return mpmath.fsum(mpmath.binomial(n, j) * p**j * (1 - p) ** (n - j) for j in range(k + 1))

    assert abs(at_most(x, upper) - A) < 1e-12
    assert abs(1 - at_most(x - 1, lower) - A) < 1e-12


def test_no_hits_and_all_hits_have_their_closed_forms():
    n = 123_456
    assert clopper_pearson(0, n) == (0.0, resolution(n))
    assert clopper_pearson(n, n) == (pytest.approx(1 - resolution(n), rel=1e-15), 1.0)
    assert resolution(n) == pytest.approx(-math.expm1(math.log(A) / n))


def test_samples_needed_uses_the_normal_quantile():
    z = float(ndtri(1 - A))
    for risk, measured in [(0.01, 0.005), (0.1, 0.09), (0.001, 0.0)]:
        zero = math.log(A) / math.log1p(-risk)
        want = zero if measured == 0 else max(zero, z * z * measured * (1 - measured) / (risk - measured) ** 2)
        assert samples_needed(risk, measured) == math.ceil(want)
    assert samples_needed(0.01, 0.02) == -1
