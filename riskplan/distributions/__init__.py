"""Distributions with exact moments: one registry for noise, initial states and parameters.

Every distribution supplies

- ``raw_moment(p)``: E[w^p], in closed form;
- ``mixed_moment(p, lam)``: E[w^p exp(i lam w)] as a complex number. Polynomial-trigonometric
  moments E[w^p cos^a(f w) sin^b(f w)] follow from it by writing cos and sin as exponentials
  (the paper's Lemmas 1 and 2 are the cases f = 1). Closed form through the characteristic
  function where it is known (normal, gamma, exponential, laplace, constant), otherwise
  Gauss quadrature matched to the density (Gauss-Legendre for uniform and truncated
  normal, Gauss-Jacobi for beta, Gauss-Hermite in log space for lognormal);
- ``sample(rng, size)``: draws with a numpy Generator (no scipy.stats on that path);
- ``moment_limit``: the smallest p whose moment E[|w|^p] is infinite (Student t's df), or
  None; a moment at or above it raises :class:`MomentUndefined`.

A mixture's moments are its components' weighted sums; the Student t's trigonometric ones
come from its normal scale-mixture form (riskplan.moments).

Nothing here samples to compute a moment.
"""

from riskplan.distributions.base import Distribution
from riskplan.distributions.bounded import Beta, TruncNormal, Uniform
from riskplan.distributions.mixture import Mixture
from riskplan.distributions.unbounded import Constant, Exponential, Gamma, Laplace, LogNormal, Normal, StudentT
from riskplan.moments import LOGNORMAL_TOLERANCE, MomentAccuracyError, MomentUndefined, trig_moment

__all__ = ["LOGNORMAL_TOLERANCE", "Beta", "Constant", "Distribution", "Exponential", "Gamma", "Laplace",
           "LogNormal", "Mixture", "MomentAccuracyError", "MomentUndefined", "Normal", "StudentT", "TruncNormal",
           "Uniform", "trig_moment"]
