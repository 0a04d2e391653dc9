"""Stage 2: compile a problem into its exact moment system (plain data).

The compiler needs sympy; the compiled system (:mod:`riskplan.compile.model`) does not, so
a run whose system comes from the cache never imports it.
"""

from riskplan.compile.model import CompiledSystem, ConstraintRows


def compile_problem(*args, **kwargs) -> CompiledSystem:
    from riskplan.compile.system import compile_problem as _compile

    return _compile(*args, **kwargs)


__all__ = ["CompiledSystem", "ConstraintRows", "compile_problem"]
