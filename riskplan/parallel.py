"""Independent tasks numbered 0..n-1 in forked worker processes, or one after another here.

Workers are forked (Linux, no other Python thread running), so what the tasks read is
inherited, not pickled; only each task's result travels back. Results come in task order,
so they never depend on the number of processes. Ctrl-C (or a failing task) terminates the
pool instead of waiting for the other tasks.
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Callable
from typing import Any, TypeVar

T = TypeVar("T")
MAX_JOBS = 8


def default_jobs() -> int:
    """The cores this process may use, at most MAX_JOBS."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, MAX_JOBS))


def can_fork() -> bool:
    return threading.active_count() == 1 and sys.platform.startswith("linux")


def run_indexed(run: Callable[[int], T], count: int, jobs: int | None, say: Callable[[str], None],
                what: str, label: Callable[[int], str]) -> list[T]:
    """``[run(0), ..., run(count - 1)]``; in up to ``jobs`` forked processes (None: the
    default) when there are several tasks, else here. ``say`` hears of each task as
    "<what> i/count" (with ``label(i)`` when they run here)."""
    jobs = min(jobs or default_jobs(), count)
    if jobs <= 1 or not can_fork():
        results = []
        for i in range(count):
            if count > 1:
                say(f"{what} {i + 1}/{count}: {label(i)}")
            results.append(run(i))
        return results
    import multiprocessing

    say(f"{count} {what}s in {jobs} processes")
    pool = multiprocessing.get_context("fork").Pool(jobs, initializer=_start_worker, initargs=(run,))
    try:
        pending = [pool.apply_async(_worker_run, (i,)) for i in range(count)]
        results = []
        for i, result in enumerate(pending):
            results.append(result.get())
            say(f"{what} {i + 1}/{count} done")
        pool.close()
        return results
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()


#: in a forked worker only: the task function, given by the pool's initializer (inherited
#: through fork, not pickled); the parent process never sets it
_WORKER_RUN: Callable[[int], Any] | None = None


def _start_worker(run: Callable[[int], Any]) -> None:
    import signal

    global _WORKER_RUN
    _WORKER_RUN = run
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle


def _worker_run(index: int) -> Any:
    assert _WORKER_RUN is not None, "not a worker of riskplan.parallel"
    return _WORKER_RUN(index)
