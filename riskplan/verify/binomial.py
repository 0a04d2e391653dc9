"""What N samples say about a frequency: exact Clopper-Pearson limits, the resolution, and
the samples that would confirm a risk.

The limits are the quantiles of the beta distribution (scipy's ``betaincinv``) computed
from the binomial tail they are defined by: the upper limit U of x hits in n solves
P(X <= x; n, U) = alpha/2, the lower L solves P(X >= x; n, L) = alpha/2. Each tail is a sum
of binomial terms from x away from the mode, where they fall off at least like a normal
density, so about nine standard deviations of terms (sqrt(n p (1 - p)), a few thousand at
10^6 samples) reach double precision; the limit is found by bisection in log p. Nothing
here needs scipy, whose import (0.3-0.5 s, most of a `verify` of 10^6 samples) it saves;
the limits agree with scipy's to 1e-9 relative up to 10^8 samples (tested).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from statistics import NormalDist

import numpy as np

CONFIDENCE = 0.999
#: at most this many evaluations of a tail per limit (about ten are used)
_STEPS = 200
#: a tail's terms are summed until the next is below this fraction of the sum
_EPS = 1e-18


def clopper_pearson(hits: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Two-sided exact binomial interval."""
    a = (1.0 - confidence) / 2
    choose = _log_choose(n, hits) if 0 < hits < n else 0.0
    lower = 0.0 if hits == 0 else _lower(hits, n, a, choose)
    upper = 1.0 if hits == n else _upper(hits, n, a, choose)
    return lower, upper


def _upper(x: int, n: int, a: float, choose: float) -> float:
    if x == 0:
        return -math.expm1(math.log(a) / n)
    # at p = x/n the lower tail is about 1/2 > a; by Hoeffding's inequality it is below a
    # once p - x/n >= sqrt(ln(1/a) / 2n)
    hi = min(x / n + math.sqrt(-math.log(a) / (2 * n)), 1.0 - 2.0**-52)
    return _root(lambda s: _log_tail(x, n, s, choose, upward=False) - math.log(a), math.log(x / n), math.log(hi))


def _lower(x: int, n: int, a: float, choose: float) -> float:
    if x == n:
        return math.exp(math.log(a) / n)
    # at p = x/n the upper tail is about 1/2 > a; at p = a e^-5 x/n it is below a
    start = math.log(x / n)
    return _root(lambda s: math.log(a) - _log_tail(x, n, s, choose, upward=True), start + math.log(a) - 5.0, start)


def _root(f: Callable[[float], float], lo: float, hi: float) -> float:
    """exp(s) where the decreasing ``f`` crosses 0 between ``lo`` (f >= 0) and ``hi`` (f <= 0):
    the Illinois method (regula falsi that halves the weight of an end kept twice), kept
    within the bracket, which it shrinks to 1e-14 in about ten evaluations."""
    f_lo, f_hi = f(lo), f(hi)
    side = 0
    for _ in range(_STEPS):
        width = hi - lo
        if width <= 1e-14 * max(1.0, abs(lo)) or f_lo == f_hi:
            break
        mid = (lo * -f_hi + hi * f_lo) / (f_lo - f_hi)
        mid = min(max(mid, lo + 1e-9 * width), hi - 1e-9 * width)
        value = f(mid)
        if value == 0:
            return math.exp(mid)
        if value > 0:
            lo, f_lo = mid, value
            if side == 1:
                f_hi *= 0.5
            side = 1
        else:
            hi, f_hi = mid, value
            if side == -1:
                f_lo *= 0.5
            side = -1
    return math.exp(0.5 * (lo + hi))


def _log_tail(x: int, n: int, log_p: float, choose: float, upward: bool) -> float:
    """log P(X >= x) (``upward``) or log P(X <= x) for X ~ Binomial(n, exp(log_p)), summed
    from x in the direction in which the terms fall (the caller keeps p on that side)."""
    p = math.exp(log_p)
    if p >= 1.0:
        return -math.inf if not upward else 0.0
    log_q = math.log1p(-p)
    head = choose + x * log_p + (n - x) * log_q
    odds = log_p - log_q if upward else log_q - log_p
    # the terms fall off within about nine standard deviations of the mode: one array then
    total, last, j, size = 1.0, 0.0, x, 64 + int(10 * math.sqrt(n * p * (1 - p)))
    while True:
        steps = np.arange(j, min(j + size, n) if upward else max(j - size, 0), 1 if upward else -1, dtype=float)
        if not len(steps):
            break
        # the ratio of the term after j to the term at j
        ratios = (np.log(n - steps) - np.log(steps + 1) if upward
                  else np.log(steps) - np.log(n - steps + 1)) + odds
        logs = last + np.cumsum(ratios)
        terms = np.exp(logs)
        total += float(terms.sum())
        last = float(logs[-1])
        j = int(steps[-1]) + (1 if upward else -1)
        if terms[-1] < _EPS * total:
            break
        size *= 2
    return head + math.log(total)


def _log_choose(n: int, x: int) -> float:
    """log C(n, x): as a sum of logs where the smaller count is at most a million (lgamma's
    difference of two numbers near n log n cancels: at n = 10^8 its error is 2e-7, which a
    limit of a few hits would inherit), else from lgamma."""
    k = min(x, n - x)
    if k <= 1_000_000:
        i = np.arange(k, dtype=float)
        return float(np.sum(np.log1p(-i / n) - np.log1p(i)) + k * math.log(n))
    return math.lgamma(n + 1) - math.lgamma(x + 1) - math.lgamma(n - x + 1)


def resolution(n: int, confidence: float = CONFIDENCE) -> float:
    """The smallest risk that ``n`` samples can tell from 0: the upper confidence limit of
    0 hits, 1 - (alpha/2)^(1/n), about 7.6/n at 99.9%."""
    return -math.expm1(math.log((1.0 - confidence) / 2) / n)


def samples_needed(risk: float, measured: float = 0.0, confidence: float = CONFIDENCE) -> int:
    """About how many samples confirm a frequency ``measured`` below ``risk``: the upper
    confidence limit must fall under ``risk`` (0 hits: ln(alpha/2)/ln(1 - risk); else the
    normal approximation z^2 p (1 - p) / (risk - p)^2)."""
    if risk >= 1.0:
        return 1
    zero = math.log((1.0 - confidence) / 2) / math.log1p(-risk)
    if measured <= 0:
        return int(math.ceil(zero))
    if measured >= risk:
        return -1  # no number of samples confirms an exceedance away
    z = NormalDist().inv_cdf(1 - (1 - confidence) / 2)
    return int(math.ceil(max(zero, z * z * measured * (1 - measured) / (risk - measured) ** 2)))
