"""Single shooting's plan where multiple shooting certifies none from the usual starts.

In multiple shooting the moments are variables, tied to the controls only where IPOPT
converges; single shooting's iterates always carry the moments of their controls. From the
usual starts multiple shooting failed where single shooting plans in seconds:
tests/assets/unicycle.yaml (six steps, unbounded controls, a plan that turns the heading
3.4 rad in a step: exit 4 after 236 s against 1.4 s), tests/assets/moments/scaled_thrust
(noise scales the thrust, four moments of q: out of 900 s against 10 s). Nor could it tell
that no plan is found: a unicycle through a gap too narrow for its risk ran out of 600 s,
where single shooting says so (exit 3) in 16 s.

So where no start of multiple shooting is certified within its share of the iterations
(``planner.START_ITERATIONS``, none going on with the rest), single shooting solves from
the same starts and decides: its plan is the one kept (the same bounds certify it on the
same moments), or its verdict (infeasible, or failed) is the solve's. Multiple shooting once
more from single shooting's plan was measured and left out: on scaled_thrust it converged to
the same plan (27.943) in 89 iterations of 8,362 variables that took 783 s, against 9 s for
single shooting's whole solve; on unicycle.yaml it left the plan (IPOPT's first step, with
the multipliers it estimates there, went to a cheaper infeasible point) and did not come back.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from riskplan.solve.planner import add_timings
from riskplan.status import Status

#: the prefix of single shooting's starts in the list of every start
PREFIX = "single shooting: "


@dataclass
class Handover:
    status: Status          # single shooting's, from the usual starts
    objective: float
    seconds: float
    every_start: bool       # every start of single shooting is certified

    def to_json(self) -> dict[str, Any]:
        return {"status": str(self.status), "objective": float(self.objective) if np.isfinite(self.objective)
                else None, "seconds": self.seconds, "every_start": self.every_start}


def hand_over(first: Any | None, run: Callable[..., Any], say: Callable[[str], None]) -> tuple[Any, Handover | None]:
    """``first`` (multiple shooting's result from the usual starts) where it is certified; else
    single shooting's result from the same starts with every start of both listed, and what
    happened. ``first`` None: multiple shooting's starts are not tried (they were, and failed,
    with fewer moments of q: the gap above then spent 15 minutes in multiple shooting with
    four). ``run(transcription=...)`` solves the problem (the planner's result)."""
    if first is not None and first.status is Status.SOLVED:
        return first, None
    why = "multiple shooting certified no start" + (" with fewer moments of q" if first is None else "")
    say(f"{why}: single shooting from the usual starts")
    started = time.perf_counter()
    single = run(transcription="single")
    handover = Handover(single.status, float(single.objective), time.perf_counter() - started,
                        all(s["certified"] for s in single.starts or []))
    single.message += (f" (single shooting's plan: {why})" if single.status is Status.SOLVED else
                       f" (single shooting's verdict: {why})")
    if first is not None:
        _listed(single, first)
    return single, handover


def _listed(single: Any, first: Any) -> None:
    """Every start in ``single``'s list (multiple shooting's, then single shooting's), the
    index of the one kept, and the time of both solves."""
    ahead = list(first.starts or [])
    single.starts = ahead + [dict(s, index=len(ahead) + i, label=PREFIX + str(s["label"]))
                             for i, s in enumerate(single.starts or [])]
    single.start = len(ahead) + (single.start or 0)
    timings: dict[str, float] = {}
    add_timings(timings, [first, single])
    single.timings = timings
