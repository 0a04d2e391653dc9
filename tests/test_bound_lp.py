"""The moments bound against an independent computation: the largest Prob(q <= 0) over all
distributions on a fine grid of atoms with the given moments, a linear program (HiGHS through
scipy), with the moment rows in Legendre polynomials so that degree 8 stays well conditioned."""

from __future__ import annotations

from math import comb

import numpy as np
import pytest
from numpy.polynomial import legendre, polynomial
from scipy import optimize, stats

from riskplan.bounds import moments as mb


def _grid_bound(moments: np.ndarray, support: float, atoms: int = 2001) -> float:
    """max sum of the weights at atoms <= 0, over weights >= 0 on [-support, support] whose
    moments are ``moments`` (normalized): on a uniform grid, then once more with the grid
    refined tenfold around the atoms that solution used."""
    mu, _ = mb.normalized(moments)
    x = np.linspace(-support, support, atoms)
    x[np.argmin(np.abs(x))] = 0.0
    value, used = _lp(mu, x, support)
    h = x[1] - x[0]
    fine = np.unique(np.concatenate([x] + [np.linspace(a - h, a + h, 21) for a in used]))
    return max(value, _lp(mu, fine, support)[0])


def _lp(mu: np.ndarray, x: np.ndarray, support: float) -> tuple[float, np.ndarray]:
    basis = [legendre.leg2poly(np.eye(len(mu))[j]) / support ** np.arange(j + 1) for j in range(len(mu))]
    A = np.array([polynomial.polyval(x, c) for c in basis])
    b = np.array([np.dot(c, mu[: len(c)]) for c in basis])
    res = optimize.linprog(-(x <= 0).astype(float), A_eq=A, b_eq=b, bounds=(0, None), method="highs",
                           options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10})
    assert res.status == 0, res.message
    return -float(res.fun), x[res.x > 1e-12]


class _UniformSum:
    """U1 + U2 + U3, each uniform on [-1/2, 1/2] (Irwin-Hall, centred)."""

    @staticmethod
    def moment(j: int) -> float:
        one = [0.0 if k % 2 else 0.5**k / (k + 1) for k in range(j + 1)]
        two = [sum(comb(a, k) * one[k] * one[a - k] for k in range(a + 1)) for a in range(j + 1)]
        return sum(comb(j, k) * two[k] * one[j - k] for k in range(j + 1))


def _shifted(base, mean: float, order: int) -> np.ndarray:
    raw = [base.moment(j) for j in range(order + 1)]
    return np.array([sum(comb(j, k) * mean ** (j - k) * raw[k] for k in range(j + 1)) for j in range(order + 1)])


def _at_risk(base, order: int, risk: float) -> np.ndarray:
    """The moments of base + m, with m where the best bound is ``risk``."""
    m = optimize.brentq(lambda m: mb.best_bound(_shifted(base, m, order)) - risk, 0.01, 30.0)
    return _shifted(base, m, order)


def _check(moments: np.ndarray) -> None:
    best = mb.best_bound(moments)
    nodes, weights = mb.canonical_through_zero(mb.normalized(moments)[0])
    seen = weights > 1e-6
    grid = _grid_bound(moments, 1.5 * float(np.max(np.abs(nodes[seen]))) + 1.0)
    assert grid <= best + 1e-6          # no distribution on the grid puts more mass on q <= 0
    if seen.all():
        assert grid == pytest.approx(best, abs=1e-6)
    # else the worst case has an atom of negligible weight far out, which the grid leaves out
    # (Gaussian q at order 8 and risk 0.05: weight 7e-11 at -10 standard units); without it
    # less mass fits below 0, and the grid bound is lower


@pytest.mark.parametrize("base", [stats.norm(0, 1), _UniformSum()], ids=["gaussian", "uniform-sum"])
@pytest.mark.parametrize("order", [4, 6, 8])
@pytest.mark.parametrize("risk", [0.1, 0.05, 0.01])
def test_the_bound_is_the_largest_mass_below_zero_of_any_distribution_with_those_moments(base, order, risk):
    _check(_at_risk(base, order, risk))


@pytest.mark.parametrize("order", [4, 6, 8])
def test_the_bound_of_a_bimodal_mixture_is_the_largest_mass_below_zero(order):
    moments = 0.97 * _shifted(stats.norm(0, 0.5), 3.0, order) + 0.03 * _shifted(stats.norm(0, 0.3), -1.0, order)
    _check(moments)
