"""The main solve from several starts, in parallel processes, and the choice among them.

Each start is solved and certified on its own (:func:`solve_from`); the plan kept is the
cheapest certified one, ties going to the lower start index. Processes are forked (Linux,
no other Python thread running), so the compiled system is inherited, not pickled; the
starts' results depend only on the starts, never on how many processes ran them.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from riskplan.solve.certify import Certification
from riskplan.solve.ipopt import STATUS_MAP, Attempt
from riskplan.solve.starts import Start
from riskplan.status import Status

MAX_JOBS = 8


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


def default_jobs() -> int:
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, MAX_JOBS))


def choose(outcomes: list[Outcome]) -> Outcome:
    """The cheapest certified outcome (ties: lower index); else the one closest to certified."""
    certified = [o for o in outcomes if o.certified]
    if certified:
        return min(certified, key=lambda o: (o.attempt.objective, o.index))
    return min(outcomes, key=lambda o: (o.shortfall(), o.index))


#: one start's main solve: (attempt, NLP size, certification or None, timings)
SolveOne = Callable[[Start], tuple[Attempt, tuple[int, int], Certification | None, dict[str, float]]]


def run_starts(points: list[Start], jobs: int | None, realize: Callable[[Start], Start], solve_one: SolveOne,
               say: Callable[[str], None]) -> list[Outcome]:
    """Every start made concrete by ``realize`` and solved by ``solve_one``; in forked
    processes when there are several starts and ``jobs`` > 1, else one after another in
    this process."""
    jobs = min(jobs or default_jobs(), len(points))
    task = _Task(points, realize, solve_one)
    if jobs <= 1 or not _can_fork():
        outcomes = []
        for i in range(len(points)):
            if len(points) > 1:
                say(f"start {i + 1}/{len(points)}: {points[i].label}")
            outcomes.append(task.run(i))
        return outcomes
    import multiprocessing

    say(f"{len(points)} starts in {jobs} processes")
    pool = multiprocessing.get_context("fork").Pool(jobs, initializer=_start_worker, initargs=(task,))
    try:
        pending = [pool.apply_async(_worker_run, (i,)) for i in range(len(points))]
        outcomes = []
        for i, result in enumerate(pending):
            outcomes.append(result.get())
            say(f"start {i + 1}/{len(points)} done")
        pool.close()
        return outcomes
    except BaseException:
        pool.terminate()  # Ctrl-C or a failure: the other solves are not waited for
        raise
    finally:
        pool.join()


def _can_fork() -> bool:
    return threading.active_count() == 1 and sys.platform.startswith("linux")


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


#: in a forked worker only: the task it runs, given by the pool's initializer (inherited
#: through fork, not pickled); the parent process never sets it
_WORKER_TASK: _Task | None = None


def _start_worker(task: _Task) -> None:
    import signal

    global _WORKER_TASK
    _WORKER_TASK = task
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle


def _worker_run(index: int) -> Outcome:
    assert _WORKER_TASK is not None, "not a multi-start worker"
    return _WORKER_TASK.run(index)
