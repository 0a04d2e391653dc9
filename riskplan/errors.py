"""The few exceptions that user code and the CLI catch.

Each carries the exit code of the contract, so the top-level handler maps an
exception to a code in one place.
"""

from __future__ import annotations

from dataclasses import dataclass


class RiskplanError(Exception):
    """Base class; an uncaught one is still a known failure, not a bug."""

    exit_code = 5


@dataclass
class Location:
    """Where in a problem file something is: file, YAML path and line."""

    file: str | None = None
    path: str | None = None
    line: int | None = None

    def __str__(self) -> str:
        head = self.file or "<problem>"
        if self.line is not None:
            head += f":{self.line}"
        if self.path:
            head += f": {self.path}"
        return head


class InputError(RiskplanError):
    """Invalid or unsupported input (exit 2). Says where, what, and what to do."""

    exit_code = 2

    def __init__(self, message: str, location: Location | None = None, hint: str | None = None):
        self.message = message
        self.location = location
        self.hint = hint
        super().__init__(self.render())

    def render(self) -> str:
        text = self.message
        if self.location is not None:
            text = f"{self.location}: {text}"
        if self.hint:
            text += f" ({self.hint})"
        return text


class InputErrors(InputError):
    """Several independent input problems found in one pass (exit 2)."""

    def __init__(self, errors: list[InputError]):
        self.errors = errors
        super().__init__("\n".join(e.render() for e in errors))

    def render(self) -> str:  # pragma: no cover - rendered once in __init__
        return "\n".join(e.render() for e in self.errors)


class InfeasibleError(RiskplanError):
    """No plan found that the bound certifies (exit 3)."""

    exit_code = 3


class SolverFailure(RiskplanError):
    """The solver failed for another reason (exit 4)."""

    exit_code = 4


class VerificationFailed(RiskplanError):
    """A measured risk exceeds its bound, or the plan is not solved (exit 1)."""

    exit_code = 1
