"""The trajectory CSV: T+1 rows of controls, state mean and spread,
and the moment bound of every obstacle."""

from __future__ import annotations

import csv
import io
from typing import Any

import numpy as np


def state_statistics(system: Any, controls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation of every original state at k = 0..T, from exact moments."""
    from riskplan.compile.centre import recentred

    system = recentred(system, controls)
    return system.state_statistics(system.propagate(controls))


def trajectory_csv(problem: Any, system: Any, controls: np.ndarray, risk_bounds: dict[str, Any],
                   status: str | None = None) -> str:
    """One row per step k = 0..T; ``status`` (of a plan that is not solved) is appended as a
    last column, so the header scripts read stays a header."""
    mean, std = state_statistics(system, controls)
    T = problem.steps
    header = ["k", "t"] + problem.control_names
    for s in problem.states:
        header += [f"{s}_mean", f"{s}_std"]
    header += [f"risk_{o.name}" for o in problem.obstacles]
    if status is not None:
        header.append("status")
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(header)
    for k in range(T + 1):
        row: list[Any] = [k, _num(k * problem.dt)]
        row += [_num(controls[k, i]) if k < T else "" for i in range(len(problem.controls))]
        for j in range(len(problem.states)):
            row += [_num(mean[k, j]), _num(std[k, j])]
        for o in problem.obstacles:
            values = risk_bounds["obstacles"].get(o.name)
            row.append("" if k == 0 or values is None else _num(values[k - 1]))
        if status is not None:
            row.append(status)
        writer.writerow(row)
    return out.getvalue()


def _num(value: float) -> str:
    value = float(value)
    return repr(value) if np.isfinite(value) else ""
