"""riskplan: risk-bounded trajectory optimization by exact moment propagation.

The pipeline runs one way: ``spec`` (load and validate a problem file) ->
``compile`` (exact moment system, plain data) -> ``nlp`` (CasADi transcription) ->
``solve`` (IPOPT) -> ``verify`` (Monte Carlo) -> ``report`` (JSON, CSV, plots).

The public names (see :mod:`riskplan.api`): ``load_problem``, ``parse_problem``,
``solve``, ``verify``, ``Solution``, ``Report``, ``Status``.
"""

import sys as _sys
import types as _types

__version__ = "0.1.0"

_PUBLIC = ("load_problem", "parse_problem", "solve", "verify", "Solution", "Report", "Status")


class _Package(_types.ModuleType):
    """``riskplan.solve`` and ``riskplan.verify`` are the API's functions; importing the
    stage packages of the same names (``riskplan.solve.planner``) must not replace them."""

    def __setattr__(self, name: str, value: object) -> None:
        if name in ("solve", "verify") and isinstance(value, _types.ModuleType):
            return
        super().__setattr__(name, value)

    def __getattr__(self, name: str) -> object:
        if name in _PUBLIC:  # imported on first use: `import riskplan` stays cheap for the CLI
            from riskplan import api

            value = getattr(api, name)
            _types.ModuleType.__setattr__(self, name, value)
            return value
        raise AttributeError(f"module 'riskplan' has no attribute '{name}'")


_sys.modules[__name__].__class__ = _Package

__all__ = list(_PUBLIC) + ["__version__"]
