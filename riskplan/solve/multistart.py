"""The main solve from several starts, in parallel processes, and the choice among them.

Each start is solved and certified on its own; the plan kept is the cheapest certified
one, ties going to the lower start index. The starts run through
:func:`riskplan.parallel.run_indexed` (forked processes: the compiled system is inherited,
not pickled), so their results never depend on how many processes ran them.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from riskplan.parallel import run_indexed
from riskplan.solve.certify import Certification
from riskplan.solve.ipopt import STATUS_MAP, Attempt
from riskplan.solve.starts import Start
from riskplan.status import Status


@dataclass
class Outcome:
    """What one start led to."""

    index: int
    label: str
    start: np.ndarray      # the start's controls
    attempt: Attempt
    size: tuple[int, int]
    cert: Certification | None
    timings: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def certified(self) -> bool:
        return (self.cert is not None and self.cert.certified
                and STATUS_MAP.get(self.attempt.solver_status) is Status.SOLVED)

    def shortfall(self) -> float:
        """How far the worst certified bound is above its risk (ratio; inf if unknown)."""
        if self.cert is None:
            return float("inf")
        worst = 0.0
        for c in self.cert.constraints:
            upper = np.asarray(c.upper, dtype=float)
            worst = max(worst, float(np.max(upper)) / c.risk if upper.size else 0.0)
        return worst if np.isfinite(worst) else float("inf")

    def summary(self) -> dict[str, Any]:
        objective = self.attempt.objective
        return {
            "index": self.index, "label": self.label,
            "objective": float(objective) if np.isfinite(objective) else None,
            "certified": self.certified, "solver_status": self.attempt.solver_status,
            "iterations": self.attempt.iterations, "seconds": round(self.seconds, 4),
        }


def choose(outcomes: list[Outcome]) -> Outcome:
    """The cheapest certified outcome (ties: lower index); else the cheapest plan the bound
    certifies where IPOPT stopped short of converging; else the one closest to certified."""
    for kept in ([o for o in outcomes if o.certified],
                 [o for o in outcomes if o.cert is not None and o.cert.certified]):
        if kept:
            return min(kept, key=lambda o: (o.attempt.objective, o.index))
    return min(outcomes, key=lambda o: (o.shortfall(), o.index))


#: one start's main solve: (attempt, NLP size, certification or None, timings)
SolveOne = Callable[[Start], tuple[Attempt, tuple[int, int], Certification | None, dict[str, float]]]


def run_starts(points: list[Start], jobs: int | None, realize: Callable[[Start], Start], solve_one: SolveOne,
               say: Callable[[str], None]) -> list[Outcome]:
    """Every start made concrete by ``realize`` and solved by ``solve_one``; in forked
    processes when there are several starts and ``jobs`` > 1, else one after another in
    this process."""
    task = _Task(points, realize, solve_one)
    return run_indexed(task.run, len(points), jobs, say, "start", lambda i: points[i].label)


@dataclass
class _Task:
    points: list[Start]
    realize: Callable[[Start], Start]
    solve_one: SolveOne

    def run(self, index: int) -> Outcome:
        started = time.perf_counter()
        start = self.realize(self.points[index])
        steered = time.perf_counter() - started
        attempt, size, cert, timings = self.solve_one(start)
        timings["starts"] = timings.get("starts", 0.0) + steered
        light = Attempt(attempt.controls, attempt.objective, attempt.solver_status, attempt.iterations,
                        attempt.seconds)
        assert start.controls is not None
        return Outcome(index, start.label, start.controls, light, size, cert, timings,
                       time.perf_counter() - started)


#: when no start is certified within its share, at most this many unfinished starts go on with
#: the rest of the iterations (a walker crossing a double integrator's path at risk 0.001: the
#: start closest to certified at 300 iterations ran out of the rest, the other converged in 365)
CONTINUED = 2


def continue_unfinished(outcomes: list[Outcome], go_on: Callable[[np.ndarray], tuple[Attempt, Any]], why: str,
                        say: Callable[[str], None]) -> None:
    """The starts that ran out of iterations go on (``go_on``: attempt and certification from
    the last controls), closest to certified first (ties: the lower index), until one is
    certified or CONTINUED have; their outcomes are replaced."""
    unfinished = [o for o in outcomes if o.attempt.solver_status == "Maximum_Iterations_Exceeded"]
    for o in sorted(unfinished, key=lambda o: (o.shortfall(), o.index))[:CONTINUED]:
        say(f"{why}: start {o.index + 1} ({o.label}) goes on")
        attempt, o.cert = go_on(o.attempt.controls)
        o.attempt = Attempt(attempt.controls, attempt.objective, attempt.solver_status,
                            attempt.iterations + o.attempt.iterations, attempt.seconds + o.attempt.seconds)
        o.seconds += attempt.seconds
        o.timings["solve"] = o.timings.get("solve", 0.0) + attempt.seconds
        if o.certified:
            return
