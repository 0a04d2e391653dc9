"""Monte Carlo of the true stochastic system.

The original dynamics (not the augmented moment system) are simulated in chunks of a
fixed size: by the compiled kernel of :mod:`riskplan.verify.native` where a C compiler is
at hand, else with numpy, vectorized over samples (the same counts either way). Chunk c
draws from its own stream, ``SeedSequence(seed).spawn(...)[c]``, so the counts depend only
on (seed, N), not on how the work is split or on the machine. Each chunk draws the initial states, then the
parameters (once per sample), then at every step a fresh draw of every noise.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from riskplan.spec.expressions import evaluate, evaluate_all
from riskplan.spec.problem import Problem
from riskplan.verify import native
from riskplan.verify.kernels import StraightLine, evaluators, page_array

CHUNK = 1 << 16   # samples per random stream (fixes the results for a given seed and N)
BLOCK = 1 << 15   # samples per block of arithmetic


@dataclass
class Counts:
    samples: int
    obstacle_hits: dict[str, np.ndarray]   # per obstacle: hits at k = 0..T
    goal_reached: int | None
    trajectory_hits: int
    seconds: float
    state_mean: np.ndarray                 # (T+1, n_states), sample means
    state_std: np.ndarray
    engine: str = "numpy"                  # what simulated: "c" (compiled) or "numpy" (or both)


def _env(problem: Problem, k: int) -> dict[str, Any]:
    return {"t": k * problem.dt, "k": float(k), "dt": problem.dt}


@dataclass
class _ChunkResult:
    hits: dict[str, np.ndarray]
    reached: int
    trajectory: int
    total: np.ndarray      # sums of the states' differences from the reference path
    total_sq: np.ndarray   # and of their squares
    kept: np.ndarray | None
    engine: str = "numpy"


def _blocks(values: dict[str, np.ndarray], parts: list[slice]) -> list[dict[str, np.ndarray]]:
    """The draws by block, each copied into a :func:`~.kernels.page_array` (arrays spread over
    their pages: the block's arithmetic on them is up to 3x faster)."""
    return [{name: (_in_page(v[part]) if np.ndim(v) else v) for name, v in values.items()} for part in parts]


def _in_page(values: np.ndarray) -> np.ndarray:
    copy = page_array(len(values))
    copy[:] = values
    return copy


def _simulate_chunk(problem: Problem, controls: np.ndarray, size: int, stream: np.random.SeedSequence,
                    keep: int, build: bool = False) -> _ChunkResult:
    """One chunk: the random numbers are drawn for the whole chunk (so the counts depend
    only on the stream), the arithmetic runs on blocks of ``BLOCK`` samples, whose arrays
    stay in the CPU cache (twice as fast as whole chunks for aerial's six balls)."""
    rng = np.random.default_rng(stream)
    ref = reference_path(problem, controls)
    function = native.kernel(problem, build)
    if function is not None:
        counts, reached, trajectory, total, total_sq, kept = native.run_chunk(function, problem, controls, size,
                                                                             rng, keep, ref)
        hits = {o.name: counts[i] for i, o in enumerate(problem.obstacles)}
        return _ChunkResult(hits, reached, trajectory, total, total_sq, kept, "c")
    return _numpy_chunk(problem, controls, size, rng, keep, ref)


def _numpy_chunk(problem: Problem, controls: np.ndarray, size: int, rng: np.random.Generator, keep: int,
                 ref: np.ndarray) -> _ChunkResult:
    T = problem.steps
    n_states = len(problem.states)
    hits = {o.name: np.zeros(T + 1, dtype=np.int64) for o in problem.obstacles}
    total = np.zeros((T + 1, n_states))
    total_sq = np.zeros((T + 1, n_states))
    kept = np.empty((T + 1, keep, n_states)) if keep else None
    parts = [slice(a, min(a + BLOCK, size)) for a in range(0, size, BLOCK)]
    states = _blocks({s: problem.initial[s].sample(rng, size) for s in problem.states}, parts)
    params = _blocks({p: d.sample(rng, size) for p, d in problem.parameters.items()}, parts)
    any_hit = np.zeros(size, dtype=bool)
    obstacles_at = evaluators([o.p.tree for o in problem.obstacles], set(problem.states) | set(problem.parameters))
    dynamics = StraightLine([problem.dynamics[s].tree for s in problem.states],
                            set(problem.states) | set(problem.noise))
    for k in range(T + 1):
        env = _env(problem, k)
        noise = (_blocks({w: d.sample(rng, size) for w, d in problem.noise.items()}, parts)
                 if k < T else [])
        for b, part in enumerate(parts):
            n = part.stop - part.start
            state = states[b]
            values = obstacles_at({**env, **state, **params[b]}, n)
            for o, value in zip(problem.obstacles, values):
                unsafe = np.broadcast_to(value <= 0, (n,))
                hits[o.name][k] += int(np.count_nonzero(unsafe))
                if k >= 1:
                    any_hit[part] |= unsafe
            for i, s in enumerate(problem.states):
                column = np.broadcast_to(state[s], (n,))
                centred = column - ref[k, i]
                total[k, i] += centred.sum()
                total_sq[k, i] += np.square(centred).sum()
                if kept is not None and part.start < keep:
                    kept[k, part.start:min(part.stop, keep), i] = column[: keep - part.start]
            if k == T:
                continue
            step = dict(env)
            step.update(state)
            step.update({u.name: float(v) for u, v in zip(problem.controls, controls[k])})
            step.update(noise[b])
            updates = dynamics(step, n)
            states[b] = {s: np.broadcast_to(v, (n,)) for s, v in zip(problem.states, updates)}
    reached = 0
    if problem.goal is not None:
        for b, part in enumerate(parts):
            final = {**_env(problem, T), **states[b], **params[b]}
            inside = np.broadcast_to(evaluate(problem.goal.p.tree, final, np.sin, np.cos) <= 0,
                                     (part.stop - part.start,))
            reached += int(np.count_nonzero(inside))
    return _ChunkResult(hits, reached, int(np.count_nonzero(any_hit)), total, total_sq, kept)


def reference_path(problem: Problem, controls: np.ndarray) -> np.ndarray:
    """The states' path with every random number at its mean, (T+1, n_states): the sums
    of the states are taken about it, so that a map far from the origin (x near 3000, std
    0.01) keeps the digits of its standard deviation (a sum of x^2 there has none left).
    Where a mean is not finite, that path is 0."""
    T = problem.steps
    env = {name: _mean(d) for name, d in {**problem.parameters, **problem.noise}.items()}
    state = {s: _mean(problem.initial[s]) for s in problem.states}
    path = np.zeros((T + 1, len(problem.states)))
    with np.errstate(all="ignore"):
        for k in range(T + 1):
            path[k] = [state[s] for s in problem.states]
            if k < T:
                step = {**env, **_env(problem, k), **state,
                        **{u.name: float(v) for u, v in zip(problem.controls, controls[k])}}
                state = dict(zip(problem.states, evaluate_all([problem.dynamics[s].tree for s in problem.states],
                                                              step, np.sin, np.cos)))
    return np.where(np.isfinite(path), path, 0.0)


def _mean(distribution: Any) -> float:
    try:
        return float(distribution.mean)
    except (ArithmeticError, ValueError, NotImplementedError):
        return 0.0


#: in a forked worker process only: the (problem, controls) it simulates, given to it at
#: start by the pool's initializer (inherited through fork, not pickled), so that its tasks
#: carry only a chunk's size and random stream; the parent process never sets it
_WORKER_TASK: tuple[Problem, np.ndarray] | None = None


def _start_worker(problem: Problem, controls: np.ndarray) -> None:
    import signal

    global _WORKER_TASK
    _WORKER_TASK = (problem, controls)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle


def _worker_chunk(size: int, stream: np.random.SeedSequence, keep: int, build: bool) -> _ChunkResult:
    assert _WORKER_TASK is not None, "not a simulation worker"
    problem, controls = _WORKER_TASK
    return _simulate_chunk(problem, controls, size, stream, keep, build)


def _chunk_runner(problem: Problem, controls: np.ndarray, workers: int, chunks: int):
    """A pool and the task it runs per chunk (size, stream, kept samples)."""
    import functools
    import multiprocessing
    import threading
    from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

    if (workers > 1 and chunks > 1 and threading.active_count() == 1
            and sys.platform.startswith("linux")):  # macOS frameworks are not fork-safe
        pool = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"),
                                   initializer=_start_worker, initargs=(problem, controls))
        return pool, _worker_chunk
    return ThreadPoolExecutor(max_workers=workers), functools.partial(_simulate_chunk, problem, controls)


def simulate(problem: Problem, controls: np.ndarray, samples: int, seed: int = 0,
             progress: Callable[[int], None] | None = None, keep: int = 0, workers: int | None = None,
             scheduler: Any = None) -> tuple[Counts, np.ndarray | None]:
    """Count collisions per obstacle and step, goal reach and trajectory collisions.

    Chunks run in parallel, each with its own random stream, so the counts do not depend on
    the number of workers. Where the process can fork safely (Linux, no other Python
    thread) the workers are forked processes, otherwise threads: numpy's expression walk
    holds the GIL, so two threads gained only 1.2x on aerial's six balls, two processes 1.8x
    (the compiled kernel releases it; numpy's random numbers still hold it).
    ``keep`` > 0 also returns the state trajectories of the first ``keep`` samples, shape
    (T+1, keep, n_states), for plots. ``scheduler`` (an open :class:`~.distributed.Scheduler`)
    runs the same chunks on Dask."""
    T = problem.steps
    controls = np.asarray(controls, dtype=float).reshape(T, len(problem.controls))
    n_chunks = max(1, math.ceil(samples / CHUNK))
    streams = np.random.SeedSequence(seed).spawn(n_chunks)
    sizes = [min(CHUNK, samples - c * CHUNK) for c in range(n_chunks)]
    wants = [max(0, min(keep - c * CHUNK, size)) for c, size in enumerate(sizes)]  # kept samples per chunk
    merged = _Merged(problem)
    started = time.perf_counter()
    workers = workers or min(os.cpu_count() or 1, 4)
    build = samples >= native.BUILD_FROM
    if scheduler is None:
        native.kernel(problem, build)  # built (or found) once, before the workers start
    pool, task = (scheduler.mapper(problem, controls) if scheduler is not None
                  else _chunk_runner(problem, controls, workers, n_chunks))
    with pool:
        futures = [pool.submit(task, size, stream, want, build)
                   for size, stream, want in zip(sizes, streams, wants)]
        try:
            for future, size in zip(futures, sizes):
                merged.add(future.result())
                if progress is not None:
                    progress(size)
        except BaseException:
            for future in futures:
                future.cancel()
            raise
    return merged.counts(problem, controls, samples, time.perf_counter() - started), merged.kept(keep)


class _Merged:
    """The chunks' results, merged in chunk order."""

    def __init__(self, problem: Problem):
        T, n_states = problem.steps, len(problem.states)
        self.shape = (T + 1, 0, n_states)
        self.hits = {o.name: np.zeros(T + 1, dtype=np.int64) for o in problem.obstacles}
        self.reached = self.trajectory = 0
        self.total = np.zeros((T + 1, n_states))
        self.total_sq = np.zeros((T + 1, n_states))
        self.kept_parts: list[np.ndarray] = []
        self.engines: set[str] = set()

    def add(self, part: _ChunkResult) -> None:
        for name in self.hits:
            self.hits[name] += part.hits[name]
        self.reached += part.reached
        self.trajectory += part.trajectory
        self.total += part.total
        self.total_sq += part.total_sq
        self.engines.add(part.engine)
        if part.kept is not None and part.kept.shape[1]:
            self.kept_parts.append(part.kept)

    def counts(self, problem: Problem, controls: np.ndarray, samples: int, seconds: float) -> Counts:
        shift = self.total / samples
        mean = reference_path(problem, controls) + shift
        std = np.sqrt(np.maximum(self.total_sq / samples - shift**2, 0.0))
        return Counts(samples, self.hits, self.reached if problem.goal is not None else None, self.trajectory,
                      seconds, mean, std, "+".join(sorted(self.engines)) or "numpy")

    def kept(self, keep: int) -> np.ndarray | None:
        if self.kept_parts:
            return np.concatenate(self.kept_parts, axis=1)
        return np.empty(self.shape) if keep else None
