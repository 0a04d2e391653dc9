"""Multiple shooting from single shooting's plan, where it certifies no plan from the usual starts.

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
the same starts, and multiple shooting once more from its plan: there its moments are
those of its controls, a point that satisfies multiple shooting's equations. The plan kept is
multiple shooting's from there where it is certified, else single shooting's own (certified by
the same bounds on the same moments); where single shooting certifies no plan either, its
verdict (infeasible, or failed) is the solve's. Every start of the three solves is listed.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from riskplan.status import Status

#: the label of multiple shooting's start from single shooting's plan
LABEL = "single shooting's plan"

#: that start's iterations: from a plan, where multiple shooting converged it took tens (the
#: order-4 plan's start of :mod:`~.loworder`: 44-74); tests/assets/unicycle.yaml ran 1000
#: (54 s) from single shooting's plan without converging (IPOPT's first step, with the
#: multipliers it estimates, leaves the plan for a cheaper infeasible point)
FROM_PLAN_ITERATIONS = 150


@dataclass
class Handover:
    status: Status          # single shooting's, from the usual starts
    objective: float
    seconds: float          # single shooting's solve and multiple shooting's from its plan
    every_start: bool       # every start of single shooting is certified
    used: bool = False      # the plan kept is multiple shooting's from single shooting's plan

    def to_json(self) -> dict[str, Any]:
        return {"status": str(self.status), "objective": float(self.objective) if np.isfinite(self.objective)
                else None, "seconds": self.seconds, "every_start": self.every_start, "used": self.used}


def hand_over(first: Any | None, run: Callable[..., Any], max_iter: int,
              say: Callable[[str], None]) -> tuple[Any, Handover | None]:
    """``first`` (multiple shooting's result from the usual starts) where it is certified; else
    the plan through single shooting as above, and what happened. ``first`` None: multiple
    shooting's starts are not tried (they were, and failed, with fewer moments of q: the
    gap above then spent 15 minutes in multiple shooting with four). ``run(guess=None,
    transcription=..., label=..., max_iter=...)`` solves the problem (the planner's result)."""
    if first is not None and first.status is Status.SOLVED:
        return first, None
    say("multiple shooting certified no start: single shooting from the same starts")
    started = time.perf_counter()
    single = run(transcription="single")
    handover = Handover(single.status, float(single.objective), 0.0,
                        all(s["certified"] for s in single.starts or []))
    again: Any = None
    if single.status is Status.SOLVED:
        say("multiple shooting from single shooting's plan")
        again = run(guess=np.array(single.controls, dtype=float), transcription="multiple", label=LABEL,
                    max_iter=min(max_iter, FROM_PLAN_ITERATIONS))
        handover.used = again.status is Status.SOLVED
    handover.seconds = time.perf_counter() - started
    kept = again if handover.used else single
    if single.status is not Status.SOLVED:
        kept.message += " (single shooting's verdict: multiple shooting certified no plan from the same starts)"
    elif not handover.used:
        kept.message += (" (single shooting's plan: multiple shooting certified no plan from the usual starts nor "
                         "from this one)")
    _listed(kept, first, single, again)
    return kept, handover


def _listed(kept: Any, first: Any | None, single: Any, again: Any | None) -> None:
    """Every start of the three solves in ``kept``'s list (multiple shooting's, single
    shooting's, multiple shooting's from its plan), the index of the one kept, and the time
    of all three."""
    solves = [s for s in (first, single, again) if s is not None]
    listed: list[dict[str, Any]] = []
    index = 0
    for solve in solves:
        prefix = "single shooting: " if solve is single else ""
        if solve is kept:
            index = len(listed) + (solve.start or 0)
        listed += [dict(s, index=len(listed) + i, label=prefix + str(s["label"]))
                   for i, s in enumerate(solve.starts or [])]
    timings: dict[str, float] = {}
    for solve in solves:
        for key, value in solve.timings.items():
            timings[key] = timings.get(key, 0.0) + value
    kept.starts, kept.start, kept.timings = listed, index, timings
