"""Planning methods, by name: ``moments`` (the exact moments and a bound on the risk: the
certified planner of :mod:`riskplan.solve`), and two baselines that certify nothing, for
comparison: ``gaussian`` (linearized mean and covariance, Gaussian quantiles) and
``scenario`` (N sampled scenarios, CVaR constraints). A baseline is a module with a
``program(problem, scenarios=..., seed=...)`` that returns a
:class:`~riskplan.methods.base.BaselineProgram`; adding one is a module and a line here."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from riskplan.methods import gaussian, scenario

#: the baselines: name -> its program builder
BASELINES: dict[str, Callable[..., Any]] = {"gaussian": gaussian.program, "scenario": scenario.program}
#: every method, the certified one first (the default)
METHODS = ("moments", *BASELINES)
DEFAULT_SCENARIOS = scenario.DEFAULT_SCENARIOS

#: what a baseline's solution says of itself, in place of a bound's certification
NOT_CERTIFIED = {
    "gaussian": "not certified: Gaussian approximation (linearized covariance, normal quantiles)",
    "scenario": "not certified: sampled scenarios (CVaR over the drawn samples)",
}

__all__ = ["BASELINES", "DEFAULT_SCENARIOS", "METHODS", "NOT_CERTIFIED"]
