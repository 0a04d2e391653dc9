"""Long horizons start from a coarse plan.

On a horizon of T >= ``LONG_HORIZON`` steps, the same problem over the same total time in
``COARSE_STEPS`` steps is solved first (with the starts the user asked for: they are cheap
there), and its controls, held over each coarse step, start the fine solve. From there the
fine plan is a few Newton steps away, and multiple shooting takes them at a cost linear in T
(its KKT matrix is block-banded), where single shooting's dense constraint Jacobian grows
as T^2. Measured on underwater_feasible (same total time, dt = 1/T): the fine solve from
the coarse plan takes 11-15 IPOPT iterations at every T from 40 to 320.

The coarse plan is only a start: the fine plan is certified on its own, and if the fine
solve from it is not certified the fine problem is solved again from its ordinary starts.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from riskplan.status import Status

#: horizons from this many steps start from a coarse plan
LONG_HORIZON = 40
#: the coarse plan's number of steps (the same total time)
COARSE_STEPS = 10


@dataclass
class CoarseStart:
    steps: int
    dt: float
    status: Status
    objective: float
    seconds: float
    controls: np.ndarray | None  # the coarse plan held over the fine steps (T, n_controls); None if not solved
    used: bool = True            # False: no coarse plan, or the fine solve from it was not certified

    def to_json(self) -> dict[str, Any]:
        return {"steps": self.steps, "dt": self.dt, "status": str(self.status),
                "objective": float(self.objective) if np.isfinite(self.objective) else None,
                "seconds": self.seconds, "used": self.used}


def applies(steps: int, enabled: bool) -> bool:
    return enabled and steps >= LONG_HORIZON


def held(controls: np.ndarray, steps: int) -> np.ndarray:
    """Coarse controls (Tc, n) held over ``steps`` fine steps spanning the same time: fine
    step k takes the coarse step that contains its start, k * Tc // T."""
    controls = np.asarray(controls, dtype=float)
    coarse = controls.shape[0]
    return controls[(np.arange(steps) * coarse) // steps]


def coarse_start(problem: Any, solve_coarse: Callable[[Any], Any], say: Callable[[str], None]) -> CoarseStart:
    """Solve ``problem`` on the coarse horizon with ``solve_coarse`` (problem -> planner
    result). Unless that plan is certified, the returned start has no controls (and the
    fine solve starts as usual)."""
    coarse = problem.with_horizon(COARSE_STEPS)
    say(f"long horizon: planning on {COARSE_STEPS} steps first")
    started = time.perf_counter()
    result = solve_coarse(coarse)
    seconds = time.perf_counter() - started
    solved = result.status is Status.SOLVED
    return CoarseStart(COARSE_STEPS, coarse.dt, result.status, result.objective, seconds,
                       held(result.controls, problem.steps) if solved else None, used=solved)
