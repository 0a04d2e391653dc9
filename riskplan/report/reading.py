"""Reading a solution file: the JSON, its controls checked against the problem, as an array.
Kept apart from the solution's schema (:mod:`riskplan.report.solution`), whose models cost
a verify process their construction (17 ms) and are not needed to read one."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from riskplan.errors import InputError, Location


def read_solution(path: str | Path, problem: Any) -> dict[str, Any]:
    """Read a solution (or any file with ``controls``) for ``problem``; only the controls are
    required, so plans from elsewhere can be checked."""
    return check_solution(read_json(path), problem, str(path))


def read_json(path: str | Path) -> Any:
    """A JSON document from ``path``; '-' reads standard input."""
    import sys

    where = "<stdin>" if str(path) == "-" else str(path)
    try:
        if str(path) == "-":
            text = sys.stdin.buffer.read().decode("utf-8")
        else:
            text = Path(path).read_text(encoding="utf-8")
        return json.loads(text)
    except FileNotFoundError:
        raise InputError("solution file not found", Location(where)) from None
    except IsADirectoryError:
        raise InputError("is a directory, not a solution file", Location(where)) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"not a JSON document: {exc}", Location(where),
                         "give the solution JSON that `riskplan solve` wrote") from None
    except OSError as exc:
        raise InputError(f"cannot be read: {exc.strerror or exc}", Location(where)) from None


def check_solution(data: Any, problem: Any, source: str) -> dict[str, Any]:
    """``data`` as a solution for ``problem``: T finite numbers per control, no others."""
    loc = Location(source)
    if not isinstance(data, dict) or not isinstance(data.get("controls"), dict):
        raise InputError("a solution needs 'controls': {name: [T numbers]}", loc)
    controls = data["controls"]
    T = problem.steps
    for c in problem.controls:
        values = controls.get(c.name)
        if not isinstance(values, list) or len(values) != T:
            raise InputError(f"controls.{c.name} must be a list of {T} numbers (one per step)",
                             Location(source, f"controls.{c.name}"))
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in values):
            raise InputError(f"controls.{c.name} has a value that is not a finite number",
                             Location(source, f"controls.{c.name}"))
    extra = set(controls) - set(problem.control_names)
    if extra:
        raise InputError(f"controls for unknown names: {', '.join(sorted(extra))}", Location(source, "controls"))
    if data.get("problem_sha256") not in (None, problem.sha256):
        data = {**data, "_sha_mismatch": True}
    return data


def controls_array(data: dict[str, Any], problem: Any):
    import numpy as np

    return np.column_stack([np.asarray(data["controls"][c.name], dtype=float) for c in problem.controls]) \
        if problem.controls else np.zeros((problem.steps, 0))
