"""Finite mixtures: w is component i with probability weights[i] (bimodal or multimodal
uncertainty, for example an obstacle that is either left or right of a lane).

Every moment is the weighted sum of the components' moments, so a mixture is as exact as
its components; central moments are taken about the mixture's mean from each component's
own central moments (a binomial shift by the component's offset from that mean), which
does not cancel when the means are large against the spreads (a map in UTM coordinates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from riskplan.distributions.base import Distribution


@dataclass(frozen=True, eq=True)
class Mixture(Distribution):
    weights: tuple[float, ...]
    components: tuple[Distribution, ...]
    name = "mixture"

    @property
    def support(self):
        ends = [c.support for c in self.components]
        return (min(lo for lo, _ in ends), max(hi for _, hi in ends))

    @property
    def moment_limit(self) -> int | None:
        limits = [c.moment_limit for c in self.components if c.moment_limit is not None]
        return min(limits) if limits else None

    def raw_moment(self, p: int) -> float:
        return float(sum(w * c.raw_moment(p) for w, c in zip(self.weights, self.components)))

    @property
    def mean(self) -> float:
        return float(sum(w * c.mean for w, c in zip(self.weights, self.components)))

    @property
    def std(self) -> float:
        return math.sqrt(max(self.central_moment(2), 0.0))

    def _central(self, p: int) -> float:
        mean = self.mean
        total = 0.0
        for w, c in zip(self.weights, self.components):
            offset = c.mean - mean
            total += w * sum(math.comb(p, j) * c.central_moment(j) * offset ** (p - j) for j in range(p + 1))
        return float(total)

    def moment_accuracy(self, p: int, trigonometric: bool) -> float:
        """The least accurate component's: each is stated against its own E[|w|^p], and
        the weighted sum of those is the mixture's."""
        return max(c.moment_accuracy(p, trigonometric) for c in self.components)

    def _mixed(self, p: int, lam: float) -> complex:
        return complex(sum(w * c.mixed_moment(p, lam) for w, c in zip(self.weights, self.components)))

    def sample(self, rng, size):
        """Each draw's component by one uniform number, then each component's draws in the
        components' order (reproducible for a seed)."""
        which = np.searchsorted(np.cumsum(self.weights[:-1]), rng.random(size), side="right")
        out = np.empty(size)
        for i, c in enumerate(self.components):
            chosen = which == i
            count = int(np.count_nonzero(chosen))
            if count:
                out[chosen] = c.sample(rng, count)
        return out

    def cdf(self, x):
        return sum(w * np.asarray(c.cdf(x), dtype=float) for w, c in zip(self.weights, self.components))

    def describe(self) -> str:
        parts = ", ".join(f"{w:g} {c.describe()}" for w, c in zip(self.weights, self.components))
        return f"mixture({parts})"
