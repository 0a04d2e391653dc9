"""Searches over control sequences with the moment NLP: the goal phase 1, the smallest
certifiable risks (``--min-risk``), and the diagnosis of a failed solve.

- Phase 1 (goal first): the deterministic twin is steered into the goal; if that plan does
  not certify the goal with room to spare, E[q]/sqrt(E[q^2]) of the goal alone is maximised
  from a few starts. The bound certifies the goal only if that ratio reaches kappa.
- The smallest common obstacle risk: bisection on the ratio every obstacle row must reach,
  each probe a feasibility solve in single shooting (whose iterates always carry
  consistent moments).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from riskplan import bounds
from riskplan.compile.model import CompiledSystem
from riskplan.nlp.nominal import nominal_program
from riskplan.nlp.steps import control_bounds
from riskplan.nlp.transcription import Objective, build
from riskplan.solve.ipopt import make_solver, run_solver

PHASE1_STARTS = 4


@dataclass
class Violation:
    constraint: str
    steps: list[int]
    best: float
    needed: float
    reason: str | None = None


def initial_guess(system: CompiledSystem) -> np.ndarray:
    """From each control's ``guess``; else the middle of its bounds, else 0 clipped to them."""
    return system.guess_controls()


def clip_to_bounds(system: CompiledSystem, controls: np.ndarray) -> np.ndarray:
    lo, hi = control_bounds(system)
    return np.clip(controls.ravel(), lo, hi).reshape(controls.shape)


def wrap_periodic(system: CompiledSystem, controls: np.ndarray) -> np.ndarray:
    """Periodic controls (angles that enter only through sin/cos) moved into one period
    around 0 where their bounds allow: the moments stay the same, and a start at theta =
    1.1 + 6*pi, which IPOPT's first step into a periodic landscape can produce, costs
    more and leaves the main solve a long way to go."""
    out = np.array(controls, dtype=float, copy=True)
    for i, period in system.control_periods().items():
        c = system.controls[i]
        wrapped = out[:, i] - period * np.round(out[:, i] / period)
        ok = ((c["low"] is None or wrapped >= c["low"]) & (c["high"] is None or wrapped <= c["high"]))
        out[:, i] = np.where(ok, wrapped, out[:, i])
    return out


def exact_bounds(system: CompiledSystem, controls: np.ndarray) -> tuple[dict[str, Any], list[np.ndarray]]:
    """The bound of every chance constraint at every step, from exactly propagated moments."""
    moments = system.propagate(controls)
    obstacles: dict[str, list[float]] = {}
    goal: float | None = None
    per_constraint = []
    for c in system.constraints:
        if c.order > 2 and c.powers is not None:
            from riskplan.bounds.moments import best_bound

            b = np.array([best_bound(c.powers[r] @ moments[k]) for r, k in enumerate(c.steps)])
        else:
            mean = np.array([c.mean[r] @ moments[k] for r, k in enumerate(c.steps)])
            second = np.array([c.second[r] @ moments[k] for r, k in enumerate(c.steps)])
            b = bounds.risk_bound(mean, second, c.bound)
        per_constraint.append(b)
        if c.kind == "goal":
            goal = float(b[0])
        else:
            obstacles[c.name] = [float(v) for v in b]
    return {"obstacles": obstacles, "goal": goal}, per_constraint


def goal_phase1(system: CompiledSystem, transcription: str, guess: np.ndarray, verbose: bool,
                starts: int = PHASE1_STARTS, enough: float = np.inf) -> tuple[float, np.ndarray, float]:
    """Maximise E[q]/sqrt(E[q^2]) of the goal alone from up to ``starts`` points, stopping
    at the first that reaches ``enough``; returns (best ratio, controls, seconds)."""
    goal = next(i for i, c in enumerate(system.constraints) if c.kind == "goal")
    started = time.perf_counter()
    program = nominal_program(system, guess)
    solver, _ = make_solver(program, verbose, max_iter=100)
    centre = wrap_periodic(system, clip_to_bounds(system, run_solver(solver, program, program.x0).controls))
    reached = _ratio(system, goal, centre) if np.all(np.isfinite(centre)) else -np.inf
    from_guess = _ratio(system, goal, guess)
    if not reached >= from_guess:
        centre, reached = guess, from_guess
    if reached >= enough:
        # the deterministic twin's plan already certifies the goal with room to spare:
        # it is the main solve's start (closer to the cost optimum than a ratio maximiser)
        return float(reached), centre, time.perf_counter() - started
    best_ratio, best_controls = -np.inf, centre
    rng = np.random.default_rng(12345)
    spread = 0.1 * (1.0 + np.abs(centre))
    candidates = [centre] + [clip_to_bounds(system, centre + spread * rng.normal(0.0, 1.0, centre.shape))
                             for _ in range(starts - 1)]
    ratio = Objective(kind="ratio", constraint=goal, row=0, regularization=1e-6)
    program = build(system, transcription, centre, objective=ratio, constraints=[])
    solver, _ = make_solver(program, verbose, max_iter=150)
    for start in candidates:
        attempt = run_solver(solver, program, program.start(system, start))
        controls = clip_to_bounds(system, attempt.controls)
        if not np.all(np.isfinite(controls)):
            continue
        value = _ratio(system, goal, controls)
        if value > best_ratio:
            best_ratio, best_controls = value, controls
        if best_ratio >= enough:
            break
    return float(best_ratio), best_controls, time.perf_counter() - started


def _row_ratio(c, row: int, moments: np.ndarray) -> float:
    """E[q]/sqrt(E[q^2]) of one constraint row; it lies in [-1, 1], and a deterministic q
    (E[q^2] = 0) counts as 1 if positive."""
    k = c.steps[row]
    mean = float(c.mean[row] @ moments[k])
    second = float(c.second[row] @ moments[k])
    return mean / np.sqrt(second) if second > 0 else (1.0 if mean > 0 else -1.0)


def _ratio(system: CompiledSystem, ci: int, controls: np.ndarray, row: int = 0) -> float:
    return _row_ratio(system.constraints[ci], row, system.propagate(controls))


@dataclass
class MinRisk:
    """The smallest risk levels the bounds certify for this problem, with the plans that
    reach them."""

    goal_ratio: float | None
    goal_controls: np.ndarray | None
    obstacle_ratio: float | None
    obstacle_controls: np.ndarray | None
    goal_risk_used: float | None   # the goal risk held while minimising the obstacle risk
    converged: bool = True         # False: no plan certified anything below risk 1, the levels mean nothing

    def levels(self, bound: str) -> dict[str, float | None]:
        return {
            "goal": None if self.goal_ratio is None else bounds.risk_of_ratio(self.goal_ratio, bound),
            "obstacles": None if self.obstacle_ratio is None else bounds.risk_of_ratio(self.obstacle_ratio, bound),
        }


def min_risk(system: CompiledSystem, transcription: str = "auto", verbose: bool = False,
             start: np.ndarray | None = None, tolerance: float = 2e-3, probes: int = 14) -> MinRisk:
    """Smallest certifiable goal risk (maximise the goal's ratio E[q]/sqrt(E[q^2]) alone), and
    smallest common obstacle risk: bisection on the ratio tau that every obstacle row must
    reach (each probe a feasibility solve, warm-started from the last certified plan), with
    the goal held at its risk, or at its minimum if that is larger."""
    transcription = "single"  # probes need consistent moments at every iterate
    goal_index = next((i for i, c in enumerate(system.constraints) if c.kind == "goal"), None)
    goal_ratio = goal_controls = None
    risks: dict[int, float] = {}
    plan = initial_guess(system) if start is None else start
    if goal_index is not None:
        goal_ratio, goal_controls, _ = goal_phase1(system, "single", initial_guess(system), verbose,
                                                   starts=PHASE1_STARTS + 2)
        goal = system.constraints[goal_index]
        floor = bounds.risk_of_ratio(goal_ratio * (1 - 1e-3), goal.bound)
        risks[goal_index] = max(goal.risk, floor)
        if start is None:
            plan = goal_controls
    obstacles = [i for i, c in enumerate(system.constraints) if c.kind == "obstacle"]
    goal_risk = risks.get(goal_index) if goal_index is not None else None
    if not obstacles:
        return MinRisk(goal_ratio, goal_controls, None, None, goal_risk)
    ratio, best, certified = best_common_obstacle_ratio(system, transcription, plan, risks, verbose, tolerance,
                                                        probes)
    bound = system.constraints[obstacles[0]].bound
    converged = certified > 0 or bounds.risk_of_ratio(ratio, bound) < 1.0
    goal_found = goal_ratio is None or bool(np.isfinite(goal_ratio))
    return MinRisk(goal_ratio, goal_controls, ratio, best, goal_risk, converged and goal_found)


def best_common_obstacle_ratio(system: CompiledSystem, transcription: str, plan: np.ndarray,
                               risks: dict[int, float], verbose: bool = False, tolerance: float = 2e-3,
                               probes: int = 14, max_iter: int = 80) -> tuple[float, np.ndarray, int]:
    """Bisection on the ratio tau that every obstacle row must reach, the constraints in
    ``risks`` (the goal) held at their levels; returns the best tau certified, its plan, and
    how many probes were certified (0: the search learned nothing)."""
    obstacles = [i for i, c in enumerate(system.constraints) if c.kind == "obstacle"]
    goal_index = next((i for i in risks if system.constraints[i].kind == "goal"), None)
    lo = _min_ratio(system, obstacles, plan)
    goal_ok = goal_index is None or _ratio(system, goal_index, plan) >= bounds.kappa(
        risks[goal_index], system.constraints[goal_index].bound) - 1e-6
    if not goal_ok:
        lo = -1.0
    best = plan
    hi = 1.0
    certified = 0
    for _ in range(probes):
        if hi - lo < tolerance:
            break
        mid = 0.5 * (lo + hi) if lo > -0.5 else max(lo + 0.5 * (hi - lo), 0.0)
        levels = dict(risks)
        for ci in obstacles:
            levels[ci] = min(bounds.risk_of_ratio(mid, system.constraints[ci].bound), 1 - 1e-9)
        program = build(system, transcription, best, risks=levels)
        solver, _ = make_solver(program, verbose, max_iter=max_iter)
        attempt = run_solver(solver, program, program.x0)
        controls = clip_to_bounds(system, attempt.controls)
        reached = _min_ratio(system, obstacles, controls) if np.all(np.isfinite(controls)) else -np.inf
        goal_ok = goal_index is None or _ratio(system, goal_index, controls) >= bounds.kappa(
            risks[goal_index], system.constraints[goal_index].bound) - 1e-6
        if reached >= mid - 1e-6 and goal_ok:
            lo, best = max(reached, mid), controls
            certified += 1
        else:
            hi = mid
    return float(lo), best, certified


def _min_ratio(system: CompiledSystem, selected: list[int], controls: np.ndarray) -> float:
    moments = system.propagate(controls)
    return float(min((_row_ratio(system.constraints[ci], r, moments)
                      for ci in selected for r in range(len(system.constraints[ci].steps))), default=np.inf))


def _diagnose_obstacles(system: CompiledSystem, transcription: str, start: np.ndarray,
                        verbose: bool) -> str | None:
    """After a failed solve: can the weakest form of the obstacle constraints, E[q] >= 0 at
    every step, be met together with the goal at its risk? If a search cannot reach even
    that, say so (exit 3); otherwise make no claim (the solver failed, exit 4)."""
    goal_index = next((i for i, c in enumerate(system.constraints) if c.kind == "goal"), None)
    obstacles = [i for i, c in enumerate(system.constraints) if c.kind == "obstacle"]
    risks = {goal_index: system.constraints[goal_index].risk} if goal_index is not None else {}

    def goal_ok(controls: np.ndarray) -> bool:
        return goal_index is None or _ratio(system, goal_index, controls) >= bounds.kappa(
            risks[goal_index], system.constraints[goal_index].bound) - 1e-6

    if _min_ratio(system, obstacles, start) >= 0 and goal_ok(start):
        return None
    levels = dict(risks)
    for ci in obstacles:
        levels[ci] = 1 - 1e-9  # kappa = 0: only E[q] >= 0 remains
    program = build(system, transcription, start, risks=levels)
    solver, _ = make_solver(program, verbose, max_iter=300)
    controls = clip_to_bounds(system, run_solver(solver, program, program.x0).controls)
    if np.all(np.isfinite(controls)) and _min_ratio(system, obstacles, controls) >= 0 and goal_ok(controls):
        return None
    held = " with the goal certified at its risk" if goal_index is not None else ""
    names = ", ".join(system.constraints[ci].name for ci in obstacles)
    return (f"no plan found that the bound certifies: a search could not keep E[p] > 0 for every "
            f"obstacle at every step{held} (obstacles: {names}; needed: bound <= their risk)")
