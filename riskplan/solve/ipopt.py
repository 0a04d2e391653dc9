"""Solving the moment NLP with IPOPT: phase 1, main solve, and an honest status.

- Phase 1 (goal first): maximise r = E[q]/sqrt(E[q^2]) of the goal alone from a few
  starting points. The bound certifies the goal only if r >= kappa; if the best r is below,
  no plan found by this search can be certified, and the answer comes in well under a
  second instead of after IPOPT's iteration limit. The best point is the main solve's
  initial guess.
- Main solve: the problem's cost under every chance constraint.
- The status is decided by evaluating the bounds exactly at the returned controls, not
  by IPOPT's word alone.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from riskplan.compile.model import CompiledSystem
from riskplan.errors import INTERRUPTED
from riskplan.nlp import bounds
from riskplan.nlp.transcription import (
    Objective,
    Program,
    auto_transcription,
    build,
    control_bounds,
    nominal_program,
)

#: IPOPT's return statuses mapped to riskplan's
STATUS_MAP = {
    "Solve_Succeeded": "solved",
    "Solved_To_Acceptable_Level": "solved",
    "Feasible_Point_Found": "solved",
    "Infeasible_Problem_Detected": "infeasible",
    "Maximum_Iterations_Exceeded": "solver_failed",
    "Maximum_CpuTime_Exceeded": "solver_failed",
    "Restoration_Failed": "solver_failed",
    "Error_In_Step_Computation": "solver_failed",
    "Search_Direction_Becomes_Too_Small": "solver_failed",
    "Diverging_Iterates": "solver_failed",
    "Invalid_Number_Detected": "solver_failed",
    "User_Requested_Stop": "solver_failed",
    "Not_Enough_Degrees_Of_Freedom": "solver_failed",
    "Invalid_Problem_Definition": "solver_failed",
    "Insufficient_Memory": "solver_failed",
    "Internal_Error": "solver_failed",
}

RISK_TOLERANCE = 1e-6
PHASE1_STARTS = 4


@dataclass
class Attempt:
    controls: np.ndarray
    objective: float
    solver_status: str
    iterations: int
    seconds: float


@dataclass
class Violation:
    constraint: str
    steps: list[int]
    best: float
    needed: float


@dataclass
class SolveResult:
    status: str
    solver_status: str
    controls: np.ndarray
    objective: float
    iterations: int
    transcription: str
    variables: int
    constraints: int
    risk_bounds: dict[str, Any]
    timings: dict[str, float]
    message: str = ""
    violations: list[Violation] = field(default_factory=list)
    phase1: dict[str, Any] = field(default_factory=dict)


@contextlib.contextmanager
def stdout_to_stderr(active: bool):
    """Keep stdout clean for ``-o -``: IPOPT prints with C's printf (file descriptor 1) or,
    through CasADi, to Python's ``sys.stdout``; both go to stderr while it runs."""
    if not active:
        yield
        return
    sys.stdout.flush()
    python_stdout = sys.stdout
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        sys.stdout = sys.stderr
        yield
    finally:
        sys.stdout = python_stdout
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


def ipopt_options(verbose: bool, max_iter: int) -> dict[str, Any]:
    return {
        "print_time": False,
        "ipopt.print_level": 5 if verbose else 0,
        "ipopt.sb": "yes",
        "ipopt.max_iter": max_iter,
        "ipopt.tol": 1e-8,
        "ipopt.constr_viol_tol": 1e-8,
    }


def make_solver(program: Program, verbose: bool = False, max_iter: int = 1000) -> tuple[Any, float]:
    """Single shooting: few variables, a deep graph: L-BFGS is cheapest (exact Hessians cost
    more to build than they save). Multiple shooting: many variables, a shallow graph: the
    exact Hessian, on the MX graph (expanding it to SX costs seconds to build)."""
    started = time.perf_counter()
    nlp = {"x": program.x, "f": program.f, "g": program.g}
    options = ipopt_options(verbose, max_iter)
    if program.extras.get("nominal"):
        pass  # small SX problem: exact Hessian
    elif program.transcription == "single":
        options["ipopt.hessian_approximation"] = "limited-memory"
    solver = ca.nlpsol("riskplan", "ipopt", nlp, options)
    return solver, time.perf_counter() - started


def run_solver(solver: Any, program: Program, x0: np.ndarray) -> Attempt:
    started = time.perf_counter()
    with stdout_to_stderr(True):
        sol = solver(x0=x0, lbx=program.lbx, ubx=program.ubx, lbg=program.lbg, ubg=program.ubg)
    done = time.perf_counter()
    stats = solver.stats()
    if INTERRUPTED.is_set() or stats.get("return_status") == "User_Requested_Stop":
        raise KeyboardInterrupt  # Ctrl-C while IPOPT ran
    x = np.asarray(sol["x"], dtype=float).ravel()
    return Attempt(
        controls=program.controls_of(x),
        objective=float(sol["f"]),
        solver_status=str(stats.get("return_status", "Unknown")),
        iterations=int(stats.get("iter_count", 0)),
        seconds=done - started,
    )


def initial_guess(system: CompiledSystem) -> np.ndarray:
    """From each control's ``guess``; else the middle of its bounds, else 0 clipped to them."""
    T = system.steps
    columns = []
    for c in system.controls:
        g = c["guess"]
        if g is None:
            lo, hi = c["low"], c["high"]
            if lo is not None and hi is not None:
                g = 0.5 * (lo + hi)
            else:
                g = float(np.clip(0.0, -np.inf if lo is None else lo, np.inf if hi is None else hi))
        columns.append(np.broadcast_to(np.asarray(g, dtype=float), (T,)).copy())
    return np.column_stack(columns) if columns else np.zeros((T, 0))


def clip_to_bounds(system: CompiledSystem, controls: np.ndarray) -> np.ndarray:
    lo, hi = control_bounds(system)
    return np.clip(controls.ravel(), lo, hi).reshape(controls.shape)


def exact_bounds(system: CompiledSystem, controls: np.ndarray) -> tuple[dict[str, Any], list[np.ndarray]]:
    """The bound of every chance constraint at every step, from exactly propagated moments."""
    moments = system.propagate(controls)
    obstacles: dict[str, list[float]] = {}
    goal: float | None = None
    per_constraint = []
    for c in system.constraints:
        mean = np.array([c.mean[r] @ moments[k] for r, k in enumerate(c.steps)])
        second = np.array([c.second[r] @ moments[k] for r, k in enumerate(c.steps)])
        b = bounds.risk_bound(mean, second, c.bound)
        per_constraint.append(b)
        if c.kind == "goal":
            goal = float(b[0])
        else:
            obstacles[c.name] = [float(v) for v in b]
    return {"obstacles": obstacles, "goal": goal}, per_constraint


def violations(system: CompiledSystem, per_constraint: list[np.ndarray],
               risks: dict[int, float] | None = None) -> list[Violation]:
    out = []
    for ci, (c, b) in enumerate(zip(system.constraints, per_constraint)):
        risk = (risks or {}).get(ci, c.risk)
        bad = [k for k, v in zip(c.steps, b) if v > risk + RISK_TOLERANCE]
        if bad:
            out.append(Violation(c.name, bad, float(max(b)), risk))
    return out


def goal_phase1(system: CompiledSystem, transcription: str, guess: np.ndarray, verbose: bool,
                starts: int = PHASE1_STARTS, enough: float = np.inf) -> tuple[float, np.ndarray, float]:
    """Maximise E[q]/sqrt(E[q^2]) of the goal alone from up to ``starts`` points, stopping
    at the first that reaches ``enough``; returns (best ratio, controls, seconds)."""
    goal = next(i for i, c in enumerate(system.constraints) if c.kind == "goal")
    rng = np.random.default_rng(12345)
    started = time.perf_counter()
    program = nominal_program(system, guess)
    solver, _ = make_solver(program, verbose, max_iter=100)
    centre = clip_to_bounds(system, run_solver(solver, program, program.x0).controls)
    if not np.all(np.isfinite(centre)) or _ratio(system, goal, centre) < _ratio(system, goal, guess):
        centre = guess
    reached = _ratio(system, goal, centre)
    if reached >= enough:
        # the deterministic twin's plan already certifies the goal with room to spare:
        # it is the main solve's start (closer to the cost optimum than a ratio maximiser)
        return float(reached), centre, time.perf_counter() - started
    best_ratio, best_controls = -np.inf, centre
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


def _ratio(system: CompiledSystem, ci: int, controls: np.ndarray, row: int = 0) -> float:
    c = system.constraints[ci]
    moments = system.propagate(controls)
    k = c.steps[row]
    mean = float(c.mean[row] @ moments[k])
    second = float(c.second[row] @ moments[k])
    return mean / np.sqrt(second) if second > 0 else (np.inf if mean > 0 else -np.inf)


def solve(system: CompiledSystem, transcription: str = "auto", verbose: bool = False,
          max_iter: int = 1000, progress: Callable[[str], None] | None = None) -> SolveResult:
    """Plan: phase 1 on the goal, then the full problem. Never raises for an infeasible or
    failed solve: the result's status says what happened."""
    say = progress or (lambda _msg: None)
    if transcription == "auto":
        transcription = auto_transcription(system)
    timings = {"nlp_build": 0.0, "solve": 0.0}
    guess = initial_guess(system)
    phase1: dict[str, Any] = {}
    overflow = _overflow_step(system, guess)
    if overflow is not None:
        return _failed_result(
            system, transcription, guess, timings, "moments_not_finite",
            f"solver failed: the moment system overflows (NaN or Inf) at step {overflow} along the "
            "initial guess; the dynamics grow too fast for this horizon (shorten it, or scale the states)")
    goal_index = next((i for i, c in enumerate(system.constraints) if c.kind == "goal"), None)
    if goal_index is not None:
        say("phase 1: can the goal be certified?")
        goal = system.constraints[goal_index]
        needed = bounds.kappa(goal.risk, goal.bound)
        margin = needed + 0.25 * (1.0 - needed)
        ratio, guess, seconds = goal_phase1(system, "single", guess, verbose, enough=margin)
        timings["phase1"] = seconds
        if not np.isfinite(ratio):
            return _failed_result(system, transcription, guess, timings, "phase1_not_finite",
                                  "solver failed: the goal's moments are not finite (NaN or Inf) at every "
                                  "starting point tried")
        best_risk = bounds.risk_of_ratio(ratio, goal.bound)
        phase1 = {"goal_ratio": ratio, "goal_ratio_needed": needed, "goal_best_bound": best_risk}
        if ratio < needed - 1e-9:
            risk_bounds, _ = exact_bounds(system, guess)
            program = build(system, transcription, guess)
            v = Violation("goal", [system.steps], best_risk, goal.risk)
            return SolveResult(
                status="infeasible", solver_status="phase1_goal_unreachable", controls=guess,
                objective=float("nan"), iterations=0, transcription=transcription,
                variables=program.size[0], constraints=program.size[1], risk_bounds=risk_bounds,
                timings=timings, violations=[v], phase1=phase1,
                message=(
                    f"no plan found that the bound certifies: the goal constraint cannot be met. "
                    f"Best {goal.bound.upper()} bound on missing the goal: {best_risk:.3f} "
                    f"(E[q]/sqrt(E[q^2]) = {ratio:.3f}); needed: <= {goal.risk:g} "
                    f"(ratio >= {needed:.3f})"
                ),
            )
    say(f"solving ({transcription} shooting)")
    started = time.perf_counter()
    program = build(system, transcription, guess)
    timings["nlp_build"] += time.perf_counter() - started
    solver, build_seconds = make_solver(program, verbose, max_iter)
    timings["nlp_build"] += build_seconds
    attempt = run_solver(solver, program, program.x0)
    timings["solve"] += attempt.seconds
    controls = attempt.controls
    finite = bool(np.all(np.isfinite(controls)))
    if finite:
        risk_bounds, per_constraint = exact_bounds(system, controls)
        viol = violations(system, per_constraint)
        finite = all(np.all(np.isfinite(b)) for b in per_constraint)
    else:
        risk_bounds, viol = {"obstacles": {}, "goal": None}, []
    mapped = STATUS_MAP.get(attempt.solver_status, "solver_failed")
    if not finite:
        status, message = "solver_failed", (
            f"solver failed ({attempt.solver_status}): the moment system produced NaN or Inf")
    elif mapped == "solved" and not viol:
        status, message = "solved", "solved: every chance constraint is certified by the bound"
    elif mapped == "solved" or mapped == "infeasible":
        status = "infeasible"
        message = "no plan found that the bound certifies: " + "; ".join(
            _describe(v) for v in viol) if viol else (
            f"no plan found that the bound certifies (IPOPT: {attempt.solver_status})")
    else:
        status = "solver_failed"
        message = f"solver failed: IPOPT returned {attempt.solver_status} after {attempt.iterations} iterations"
        if viol:
            message += "; at the last iterate " + "; ".join(_describe(v) for v in viol)
    has_obstacles = any(c.kind == "obstacle" for c in system.constraints)
    if status != "solved" and finite and viol and has_obstacles:
        say("diagnosing: can the obstacles be certified together with the goal?")
        # the search runs in single shooting, whose iterates always carry consistent moments
        diagnosis = _diagnose_obstacles(system, "single", guess, verbose)
        if diagnosis is not None:
            status, message = "infeasible", diagnosis + "; at the last iterate " + "; ".join(
                _describe(v) for v in viol)
    return SolveResult(
        status=status, solver_status=attempt.solver_status, controls=controls,
        objective=attempt.objective, iterations=attempt.iterations, transcription=transcription,
        variables=program.size[0], constraints=program.size[1], risk_bounds=risk_bounds,
        timings=timings, message=message, violations=viol, phase1=phase1,
    )


def _overflow_step(system: CompiledSystem, controls: np.ndarray) -> int | None:
    with np.errstate(all="ignore"):
        moments = system.propagate(controls)
    bad = ~np.all(np.isfinite(moments), axis=1)
    return int(np.argmax(bad)) if bad.any() else None


def _failed_result(system: CompiledSystem, transcription: str, controls: np.ndarray,
                   timings: dict[str, float], solver_status: str, message: str) -> SolveResult:
    return SolveResult(
        status="solver_failed", solver_status=solver_status, controls=controls, objective=float("nan"),
        iterations=0, transcription=transcription, variables=int(controls.size), constraints=0,
        risk_bounds={"obstacles": {c.name: [1.0] * len(c.steps) for c in system.constraints
                                   if c.kind == "obstacle"}, "goal": 1.0 if any(
            c.kind == "goal" for c in system.constraints) else None},
        timings=timings, message=message,
    )


def _diagnose_obstacles(system: CompiledSystem, transcription: str, start: np.ndarray,
                        verbose: bool) -> str | None:
    """After a failed solve: with the goal held at its risk, the smallest common obstacle
    bound a search finds. If it exceeds what an obstacle needs, say so (exit 3)."""
    goal_index = next((i for i, c in enumerate(system.constraints) if c.kind == "goal"), None)
    risks = {goal_index: system.constraints[goal_index].risk} if goal_index is not None else {}
    ratio, _, certified = best_common_obstacle_ratio(system, transcription, start, risks, verbose, probes=8,
                                                     tolerance=1e-2, max_iter=300)
    blocked = [c for c in system.constraints if c.kind == "obstacle" and ratio < bounds.kappa(c.risk, c.bound)]
    if not blocked or (not certified and ratio >= 0):
        # nothing learned beyond the start: no claim (exit 4, the solver failed); with no
        # probe certified from a start that misses E[q] >= 0, not even that was reachable
        return None
    found = {c.name: bounds.risk_of_ratio(ratio, c.bound) for c in blocked}
    held = " with the goal certified at its risk" if goal_index is not None else ""
    parts = ", ".join(f"{name} {value:.4f} (needed <= {c.risk:g})" for (name, value), c in zip(found.items(), blocked))
    return (f"no plan found that the bound certifies: the obstacles cannot all be met{held}; "
            f"the smallest common bound a search found is {parts}")


def _describe(v: Violation) -> str:
    steps = ", ".join(str(k) for k in v.steps[:8]) + (" ..." if len(v.steps) > 8 else "")
    return f"{v.constraint} at step(s) {steps}: best bound {v.best:.4f}, needed <= {v.needed:g}"


@dataclass
class MinRisk:
    """The smallest risk levels the bounds certify for this problem, with the plans that
    reach them."""

    goal_ratio: float | None
    goal_controls: np.ndarray | None
    obstacle_ratio: float | None
    obstacle_controls: np.ndarray | None
    goal_risk_used: float | None   # the goal risk held while minimising the obstacle risk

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
    if not obstacles:
        return MinRisk(goal_ratio, goal_controls, None, None, risks.get(goal_index))
    ratio, best, _ = best_common_obstacle_ratio(system, transcription, plan, risks, verbose, tolerance, probes)
    return MinRisk(goal_ratio, goal_controls, ratio, best, risks.get(goal_index))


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
    worst = np.inf
    for ci in selected:
        c = system.constraints[ci]
        for r, k in enumerate(c.steps):
            mean = float(c.mean[r] @ moments[k])
            second = float(c.second[r] @ moments[k])
            ratio = mean / np.sqrt(second) if second > 0 else (1.0 if mean > 0 else -1.0)
            worst = min(worst, ratio)
    return float(worst)
