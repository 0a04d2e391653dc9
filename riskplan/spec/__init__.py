"""Stage 1: load a problem file and validate it into a :class:`Problem`."""

from riskplan.spec.problem import (
    Constraint,
    Control,
    Expression,
    Problem,
    Scene,
    load_problem,
    load_scene,
    problem_from_text,
)

__all__ = ["Constraint", "Control", "Expression", "Problem", "Scene", "load_problem", "load_scene", "problem_from_text"]
