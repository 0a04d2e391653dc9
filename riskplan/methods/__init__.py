"""Planning methods, by name: ``moments`` (the exact moments and a bound on the risk: the
certified planner of :mod:`riskplan.solve`), and two baselines that certify nothing, for
comparison: ``gaussian`` (linearized mean and covariance, Gaussian quantiles) and
``scenario`` (N sampled scenarios, CVaR constraints). A baseline is a module with a
``program(problem, scenarios=..., seed=...)`` that returns a
:class:`~riskplan.methods.base.BaselineProgram`; adding one is a module and a line in
``BASELINES``. The modules are imported when used (a moments solve never loads them)."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

#: the baselines: name -> the module whose ``program`` builds its NLP
BASELINES = {"gaussian": "riskplan.methods.gaussian", "scenario": "riskplan.methods.scenario"}
#: every method, the certified one first (the default)
METHODS = ("moments", *BASELINES)
#: the scenario method's samples when the user gives no ``--scenarios``
DEFAULT_SCENARIOS = 100

#: what a baseline's solution says of itself, in place of a bound's certification
NOT_CERTIFIED = {
    "gaussian": "not certified: Gaussian approximation (linearized covariance, normal quantiles)",
    "scenario": "not certified: sampled scenarios (CVaR over the drawn samples)",
}


def program_builder(method: str) -> Callable[..., Any]:
    builder: Callable[..., Any] = importlib.import_module(BASELINES[method]).program
    return builder


__all__ = ["BASELINES", "DEFAULT_SCENARIOS", "METHODS", "NOT_CERTIFIED", "program_builder"]
