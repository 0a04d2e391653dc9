"""The outcome of a solve: one enum for every stage that decides or reads it."""

from __future__ import annotations

from enum import StrEnum


class Status(StrEnum):
    """The solution JSON's ``status`` (a string enum: it serializes and compares as text)."""

    SOLVED = "solved"
    INFEASIBLE = "infeasible"
    SOLVER_FAILED = "solver_failed"

    @property
    def exit_code(self) -> int:
        return {Status.SOLVED: 0, Status.INFEASIBLE: 3, Status.SOLVER_FAILED: 4}[self]
