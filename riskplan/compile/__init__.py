"""Stage 2: compile a problem into its exact moment system (plain data)."""

from riskplan.compile.system import CompiledSystem, ConstraintRows, compile_problem

__all__ = ["CompiledSystem", "ConstraintRows", "compile_problem"]
