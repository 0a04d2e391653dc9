"""Planning: phase 1 on the goal, the main solve, and an honest status.

The status is decided by evaluating the bounds exactly at the returned controls, not by
IPOPT's word alone: ``solved`` only if every chance constraint is certified there.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from riskplan import bounds, interrupts
from riskplan.compile.centre import recentred
from riskplan.compile.model import CompiledSystem
from riskplan.errors import InputError, Location
from riskplan.nlp.memory import available_memory, memory_estimate
from riskplan.nlp.transcription import Program, auto_transcription, build
from riskplan.numbers import digits
from riskplan.solve.certify import Certification
from riskplan.solve.fromstart import solve_from
from riskplan.solve.ipopt import STATUS_MAP, Attempt, Solvers
from riskplan.solve.multistart import choose, continue_unfinished, run_starts
from riskplan.solve.refine import refine
from riskplan.solve.search import (
    Violation,
    _diagnose_obstacles,
    clip_to_bounds,
    exact_bounds,
    goal_phase1,
    initial_guess,
)
from riskplan.solve.starts import Start, realized, starting_points
from riskplan.solve.usable import fewer_moments
from riskplan.status import Status


@dataclass
class SolveResult:
    status: Status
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
    system: CompiledSystem | None = None           # centred on the returned plan
    bound_check: dict[str, Any] | None = None      # per constraint: the certified bound and its error
    certificates: dict[str, Any] | None = None     # moments bounds: the polynomial g and moments per step
    starts: list[dict[str, Any]] = field(default_factory=list)  # every start's outcome
    start: int = 0                                  # the index of the start kept
    full_certificate: dict[str, Any] | None = None  # the solve with full certificates (see riskplan.solve.refine)
    handover: Any = None                            # single shooting decided for multiple (see .handover)


def solve(system: CompiledSystem, transcription: str = "auto", verbose: bool = False, max_iter: int = 1000,
          progress: Callable[[str], None] | None = None, starts: int | None = None, seed: int = 0,
          jobs: int | None = None, guess: np.ndarray | None = None, label: str = "coarse plan",
          going_on: bool = True, full: frozenset[int] = frozenset()) -> SolveResult:
    """Plan: phase 1 on the goal, then the full problem from ``starts`` starting points (None:
    one per way round the obstacles the twin crosses, :mod:`~.starts`), in up to ``jobs``
    processes. A ``guess`` (a coarse horizon's or a lower order's plan: :mod:`~.coarse`,
    :mod:`~.loworder`) is the one start instead, named ``label``; ``auto`` then takes multiple
    shooting on a long horizon. Without ``going_on`` a start has at most ``START_ITERATIONS``
    and none goes on (:mod:`~.handover` follows). The moments-bound constraints in ``full``
    (by index) are bounded with the full certificate from the start (:mod:`~.refine`). Never
    raises for an infeasible or failed solve: the result's status says what happened."""
    say = progress or (lambda _msg: None)
    near = guess is not None
    if transcription == "auto":
        transcription = auto_transcription(system, near)
    _check_memory(system, transcription)
    timings = {"nlp_build": 0.0, "solve": 0.0}
    # the compiled system is centred on its deterministic twin
    guess = initial_guess(system) if guess is None else clip_to_bounds(system, guess)
    overflowed = _overflowed(system, transcription, guess, timings)
    if overflowed is not None:
        return overflowed
    if near:
        points, phase1 = [Start(label, guess)], {}
    else:
        guess, phase1, failed = _phase1(system, transcription, guess, verbose, timings, say)
        if failed is not None:
            return failed
        points = _starting_points(system, guess, starts, seed, verbose, timings)
    say(f"solving ({transcription} shooting" + (f", {len(points)} starts)" if len(points) > 1 else ")"))
    system = recentred(system, guess)
    started = time.perf_counter()
    program = build(system, transcription, guess, full=full)
    interrupts.check()  # Ctrl-C while CasADi built the program

    def iterating(iteration: int, objective: float, violation: float) -> None:
        say(f"solving ({transcription} shooting): iteration {iteration}, objective {objective:.6g}, "
            f"constraint violation {violation:.2e}")

    # IPOPT's iterations on the status line when one start runs here (workers do not print)
    per_start = max_iter if len(points) == 1 and going_on else min(max_iter, START_ITERATIONS)
    shares = _shares(system, program, per_start)
    solvers = Solvers(program, verbose, shares[0],
                      iterating if progress is not None and len(points) == 1 else None, near=near)
    solvers.prepare(exact=len(points) > 1)  # built once, before the workers fork
    timings["nlp_build"] += time.perf_counter() - started

    def solve_one(start: Start):
        return solve_from(system, transcription, program, solvers, start, verbose, max_iter, shares[1])

    outcomes = run_starts(points, jobs, lambda s: realized(system, guess, s, verbose), solve_one, say)
    if per_start < max_iter and going_on and not any(o.certified for o in outcomes):
        go_on = _going_on(system, transcription, program, verbose, max_iter - per_start, near)
        continue_unfinished(outcomes, go_on, f"no start certified within {per_start} iterations", say)
    add_timings(timings, outcomes)
    best = choose(outcomes)
    attempt, size, cert, refinement = _refined(best, transcription, verbose, max_iter, timings, say, full)
    result = _judged(system, transcription, attempt, size, cert, best.start, verbose, timings, phase1, say)
    return _with_starts(result, outcomes, best.index, refinement)


def _with_starts(result: SolveResult, outcomes: list[Any], kept: int, refinement: Any) -> SolveResult:
    """The result with every start's outcome, the one kept, and what full certificates did."""
    result.starts = [o.summary() for o in outcomes]
    result.start = kept
    result.full_certificate = refinement.to_json() if refinement is not None else None
    if result.status is Status.INFEASIBLE:
        result.message += (f" (from {len(outcomes)} start{'s' if len(outcomes) > 1 else ''}: try more with "
                           "--starts N, or give the controls a guess)")
    return result


def _refined(best: Any, transcription: str, verbose: bool, max_iter: int, timings: dict[str, float],
             say: Callable[[str], None], full: frozenset[int]):
    """The kept start's plan, or where a one-square certificate falls short of the best bound
    (on a constraint not in ``full`` already), the plan solved with full certificates
    (:mod:`~.refine`) if certified and cheaper; and how."""
    if not best.certified or best.cert is None:
        return best.attempt, best.size, best.cert, None
    refined = refine(best.attempt, best.cert, transcription, verbose, max_iter, timings, say, full)
    if refined is None:
        return best.attempt, best.size, best.cert, None
    if refined[3].used:
        return refined
    return best.attempt, best.size, best.cert, refined[3]


#: with several starts, each runs at most this many IPOPT iterations (certified starts take
#: 15-60; on aerial.yaml with the moments bound one diverged for 1000, 65 s); when none is
#: certified, some of the unfinished go on with the rest (multistart.continue_unfinished)
START_ITERATIONS = 300


def _shares(system: CompiledSystem, program: Program, iterations: int) -> tuple[int, int]:
    """A start's iterations in the program as built and in its fallback variables: all in
    the first where there are none; else half each, or where the fallback goes first (a
    state is an angle, where the moments about the start failed on every file measured)
    two thirds in it."""
    if program.method.fallback(system) is None:
        return iterations, 0
    if program.method.fallback_first(system):
        return max(iterations // 3, 1), max(iterations - iterations // 3, 1)
    return max(iterations // 2, 1), max(iterations // 2, 1)


def _going_on(system: CompiledSystem, transcription: str, program: Program, verbose: bool, rest: int, near: bool):
    """How an unfinished start goes on from its last controls: as it went, with ``rest``
    iterations (in multiple shooting shared with the variables it falls back to as in
    ``_shares``: unicycle_two_posts converged there from no start within its
    share, and from the one that went on in 23 central iterations; underwater_feasible's
    starts cut at two iterations each went on in central moments alone for 996 without
    converging). Returns (attempt, certification)."""
    shares = _shares(system, program, rest)
    solvers = Solvers(program, verbose, shares[0], near=near)

    def go_on(controls: np.ndarray) -> tuple[Attempt, Any]:
        attempt, _, cert, _ = solve_from(system, transcription, program, solvers, Start("", controls), verbose, rest,
                                         shares[1])
        return attempt, cert
    return go_on


def shared_starts(system: CompiledSystem, starts: int | None, seed: int,
                  verbose: bool = False) -> tuple[np.ndarray, list[Start]]:
    """The main solve's guess after phase 1 and its starting points, for a baseline (phase 1's
    verdict on the goal is not used)."""
    guess, _, _ = _phase1(system, "single", initial_guess(system), verbose, {}, lambda _msg: None)
    return guess, starting_points(system, guess, starts, seed, verbose)


def add_timings(timings: dict[str, float], outcomes: list[Any]) -> None:
    """Each of ``outcomes``' timings added into ``timings``, stage by stage."""
    for o in outcomes:
        for key, value in o.timings.items():
            timings[key] = timings.get(key, 0.0) + value


def _starting_points(system: CompiledSystem, guess: np.ndarray, starts: int | None, seed: int, verbose: bool,
                     timings: dict[str, float]) -> list[Start]:
    started = time.perf_counter()
    points = starting_points(system, guess, starts, seed, verbose)
    timings["starts"] = time.perf_counter() - started
    return points


def _phase1(system: CompiledSystem, transcription: str, guess: np.ndarray, verbose: bool,
            timings: dict[str, float], say: Callable[[str], None]):
    """Phase 1 on the goal: (the main solve's guess, what phase 1 found, or the result that
    ends the solve when the goal cannot be certified or its moments are not finite)."""
    phase1: dict[str, Any] = {}
    goal_index = next((i for i, c in enumerate(system.constraints) if c.kind == "goal"), None)
    if goal_index is not None:
        say("phase 1: can the goal be certified?")
        goal = system.constraints[goal_index]
        needed = bounds.kappa(goal.risk, goal.bound)
        margin = needed + 0.25 * (1.0 - needed)
        ratio, guess, seconds = goal_phase1(system, "single", guess, verbose, enough=margin)
        timings["phase1"] = seconds
        if not np.isfinite(ratio):
            return guess, phase1, _failed_result(
                system, transcription, guess, timings, "phase1_not_finite",
                "solver failed: the goal's moments are not finite (NaN or Inf) at every starting point tried")
        best_risk = bounds.risk_of_ratio(ratio, goal.bound)
        phase1 = {"goal_ratio": ratio, "goal_ratio_needed": needed, "goal_best_bound": best_risk}
        # with more moments than two, a short ratio proves nothing: the main solve decides
        if ratio < needed - 1e-9 and bounds.get(goal.bound).ratio_is_necessary:
            risk_bounds, _ = exact_bounds(system, guess)
            program = build(system, transcription, guess)
            v = Violation("goal", [system.steps], best_risk, goal.risk)
            return guess, phase1, SolveResult(
                status=Status.INFEASIBLE, solver_status="phase1_goal_unreachable", controls=guess,
                objective=float("nan"), iterations=0, transcription=transcription,
                variables=program.size[0], constraints=program.size[1], risk_bounds=risk_bounds,
                timings=timings, violations=[v], phase1=phase1,
                message=(
                    f"no plan found that the bound certifies: the goal constraint cannot be met. "
                    f"Best {goal.bound.upper()} bound on missing the goal: {digits(best_risk, goal.risk, 3)} "
                    f"(E[q]/sqrt(E[q^2]) = {digits(ratio, needed, 3)}); needed: <= {goal.risk:g} "
                    f"(ratio >= {needed:.3f})"
                ),
            )
    return guess, phase1, None


def _judged(system, transcription, attempt, size, cert, guess, verbose, timings, phase1, say) -> SolveResult:
    """The status: ``solved`` only if IPOPT succeeded and every bound is certified."""
    controls = attempt.controls
    finite = cert is not None and all(np.all(np.isfinite(c.values)) for c in cert.constraints)
    if cert is not None:
        risk_bounds, viol = cert.risk_bounds(), certified_violations(cert)
    else:
        risk_bounds, viol = {"obstacles": {}, "goal": None}, []
    mapped = STATUS_MAP.get(attempt.solver_status, Status.SOLVER_FAILED)
    if not finite:
        status, message = Status.SOLVER_FAILED, (
            f"solver failed ({attempt.solver_status}): the moment system produced NaN or Inf")
    elif mapped is Status.SOLVED and not viol:
        status, message = Status.SOLVED, "solved: every chance constraint is certified by the bound"
    elif cert is not None and cert.certified:
        # IPOPT stopped (its own rows, with their margin, not met: restoration, a limit) at a
        # plan the bound certifies: a plan, though perhaps not a local optimum
        status, message = Status.SOLVED, (
            f"solved: every chance constraint is certified by the bound (IPOPT stopped with "
            f"{attempt.solver_status} at this plan, which may not be a local optimum: more --starts may find "
            "a cheaper one)")
    elif mapped in (Status.SOLVED, Status.INFEASIBLE):
        status = Status.INFEASIBLE
        message = "no plan found that the bound certifies: " + "; ".join(
            _describe(v) for v in viol) if viol else (
            f"no plan found that the bound certifies (IPOPT: {attempt.solver_status})")
    else:
        status = Status.SOLVER_FAILED
        message = f"solver failed: IPOPT returned {attempt.solver_status} after {attempt.iterations} iterations"
        if viol:
            message += "; at the last iterate " + "; ".join(_describe(v) for v in viol)
    has_obstacles = any(c.kind == "obstacle" for c in system.constraints)
    # two moments (VP, Cantelli, and the moments bound at order 2) certify only above a ratio
    ratios_decide = all(bounds.get(c.bound).ratio_is_necessary or c.order <= 2 for c in system.constraints)
    if status is not Status.SOLVED and finite and viol and has_obstacles and ratios_decide:
        say("diagnosing: can the obstacles be certified together with the goal?")
        # the search runs in single shooting, whose iterates always carry consistent moments
        diagnosis = _diagnose_obstacles(system, "single", guess, verbose)
        if diagnosis is not None:
            status, message = Status.INFEASIBLE, diagnosis + "; at the last iterate " + "; ".join(
                _describe(v) for v in viol)
    elif status is not Status.SOLVED and finite and viol and has_obstacles:
        message += (" (with more than two moments of q no ratio is necessary, so riskplan cannot tell an "
                    "infeasible problem from a hard one: --bound cantelli can, with its looser bound)")
    return SolveResult(
        status=status, solver_status=attempt.solver_status, controls=controls,
        objective=attempt.objective, iterations=attempt.iterations, transcription=transcription,
        variables=size[0], constraints=size[1], risk_bounds=risk_bounds,
        timings=timings, message=message, violations=viol, phase1=phase1,
        system=cert.system if cert is not None else system,
        bound_check=cert.to_json() if cert is not None else None,
        certificates=cert.certificates_json() if cert is not None else None,
    )


def certified_violations(cert: Certification) -> list[Violation]:
    """Constraints whose certified bound (with its error) exceeds the risk at some step."""
    out = []
    for c in cert.constraints:
        bad = [k for k, v in zip(c.steps, c.upper) if not v <= c.risk]
        if bad:
            out.append(Violation(c.name, bad, float(np.max(c.upper)), c.risk,
                                 next((c.reasons[k] for k in bad if k in c.reasons), None) or fewer_moments(c, bad)))
    if not cert.mission_certified:
        assert cert.mission_bound is not None and cert.system.mission_risk is not None
        out.append(Violation("mission (any obstacle, any step)", list(range(1, cert.system.steps + 1)),
                             cert.mission_bound, cert.system.mission_risk,
                             "the sum of the per-step bounds (Boole's inequality)"))
    return out


def _overflowed(system: CompiledSystem, transcription: str, guess: np.ndarray,
                timings: dict[str, float]) -> SolveResult | None:
    """The failed result where the moments overflow along ``guess``, else None."""
    overflow = _overflow_step(system, guess)
    if overflow is None:
        return None
    return _failed_result(
        system, transcription, guess, timings, "moments_not_finite",
        f"solver failed: the moment system overflows (NaN or Inf) at step {overflow} along the "
        "initial guess; the dynamics grow too fast for this horizon (shorten it, or scale the states)")


def _overflow_step(system: CompiledSystem, controls: np.ndarray) -> int | None:
    with np.errstate(all="ignore"):
        moments = system.propagate(controls)
    bad = ~np.all(np.isfinite(moments), axis=1)
    return int(np.argmax(bad)) if bad.any() else None


def _failed_result(system: CompiledSystem, transcription: str, controls: np.ndarray,
                   timings: dict[str, float], solver_status: str, message: str) -> SolveResult:
    return SolveResult(
        status=Status.SOLVER_FAILED, solver_status=solver_status, controls=controls, objective=float("nan"),
        iterations=0, transcription=transcription, variables=int(controls.size), constraints=0,
        risk_bounds={"obstacles": {c.name: [1.0] * len(c.steps) for c in system.constraints
                                   if c.kind == "obstacle"}, "goal": 1.0 if any(
            c.kind == "goal" for c in system.constraints) else None},
        timings=timings, message=message,
    )


def _describe(v: Violation) -> str:
    steps = ", ".join(str(k) for k in v.steps[:8]) + (" ..." if len(v.steps) > 8 else "")
    text = f"{v.constraint} at step(s) {steps}: best bound {digits(v.best, v.needed)}, needed <= {v.needed:g}"
    return text + (f" ({v.reason})" if v.reason else "")


def _check_memory(system: CompiledSystem, transcription: str) -> None:
    """A horizon whose NLP would not fit in memory is an input error, said before building."""
    need, have = memory_estimate(system, transcription), available_memory()
    if have is not None and need > 0.8 * have:
        other = "multiple" if transcription == "single" else "single"
        raise InputError(
            f"the {transcription}-shooting NLP for T = {system.steps} ({system.size} moments) needs about "
            f"{need / 2**30:.1f} GiB; {have / 2**30:.1f} GiB is available",
            Location(None, "horizon.steps"),
            f"shorten the horizon, or try --transcription {other} (about "
            f"{memory_estimate(system, other) / 2**30:.2g} GiB)")
