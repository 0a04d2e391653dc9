"""The stages chained for each command; the CLI only parses arguments and prints."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from riskplan import interrupts
from riskplan.bounds import BOUNDS
from riskplan.errors import InfeasibleError, SolverFailure
from riskplan.options import SolveOptions
from riskplan.spec import Problem, load_problem
from riskplan.status import Status


@dataclass
class SolveRun:
    problem: Problem
    system: Any
    result: Any
    document: dict[str, Any]
    written: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    csv: str | None = None    # the trajectory CSV, when one was asked for


def compile_file(path: str | Path, use_cache: bool = True):
    """Load, validate and compile; returns (problem, system, timings)."""
    started = time.perf_counter()
    problem = load_problem(path)
    parsed = time.perf_counter()
    from riskplan.compile.cache import compiled

    system, hit = compiled(problem, use_cache)
    done = time.perf_counter()
    return problem, system, {"parse": parsed - started, "compile": done - parsed, "cache_hit": hit}


def solve_problem(problem: Problem, options: SolveOptions | None = None,
                  progress: Callable[[str], None] | None = None, use_cache: bool = True,
                  started: float | None = None, two_moments_only: bool = False) -> SolveRun:
    """Compile (or load from the cache), solve, certify, and check VP's assumption.
    ``two_moments_only`` (for --min-risk) refuses, before the solve, a compiled problem whose
    moments bound uses more than two moments."""
    started = time.perf_counter() - problem.parse_seconds if started is None else started
    from riskplan.report.solution import solution_document
    from riskplan.solve.loworder import higher_order_hint

    options = options or SolveOptions()
    if options.method != "moments":
        return _baseline_run(problem, options, progress, use_cache, started)
    problem = with_options(problem, options)
    compiling = time.perf_counter()
    system, cache_hit = _compiled(problem, options, use_cache)
    if two_moments_only:
        from riskplan.minrisk import refuse_higher_orders

        refuse_higher_orders(system)
    timings = {"parse": problem.parse_seconds, "compile": time.perf_counter() - compiling}
    solved, more = _solved(problem, system, options, use_cache, progress), None
    if solved[0].status in (Status.INFEASIBLE, Status.SOLVER_FAILED) and not two_moments_only:
        problem, system, solved, more = _with_more_moments(problem, system, options, use_cache, progress, solved)
    result, coarse, low = solved
    if result.status in (Status.INFEASIBLE, Status.SOLVER_FAILED):
        result.message += more.note() if more is not None and more.moments else higher_order_hint(problem, system)
    if coarse is not None:
        timings["coarse"] = coarse.seconds
    if low is not None:
        timings["low_order"] = low.seconds
    timings["nlp_build"] = result.timings.get("nlp_build", 0.0)
    timings["solve"] = result.timings.get("solve", 0.0) + result.timings.get("phase1", 0.0)
    for stage in ("phase1", "certify"):
        if stage in result.timings:
            timings[stage] = result.timings[stage]
    warnings, unimodality = [], []
    if result.status is Status.SOLVED and result.bound_check:
        from riskplan.verify.unimodality import binding_steps, dip_tests

        checked = time.perf_counter()
        unimodality = dip_tests(problem, result.controls, binding_steps(result.bound_check))
        warnings = [r.warning() for r in unimodality if r.rejected]
        timings["unimodality"] = time.perf_counter() - checked
    if result.status is Status.SOLVED:
        from riskplan.solve.between import crossing_warnings
        from riskplan.solve.usable import lowered_warnings

        warnings += crossing_warnings(problem, result.system or system, result.controls)
        warnings += lowered_warnings(system, result.system or system)
    timings["total"] = time.perf_counter() - started
    document = solution_document(problem, system, result, timings)
    document["warnings"] = warnings
    document["notes"] = list(system.notes)
    if unimodality:
        document["unimodality"] = [r.to_json() for r in unimodality]
    document["compile_cache"] = "hit" if cache_hit else ("miss" if use_cache else "off")
    for key, part in (("coarse", coarse), ("low_order", low), ("more_moments", more),
                      ("handover", getattr(result, "handover", None))):
        if part is not None:
            document[key] = part.to_json()
    return SolveRun(problem, result.system or system, result, document)


def _baseline_run(problem: Problem, options: SolveOptions, progress: Callable[[str], None] | None,
                  use_cache: bool, started: float) -> SolveRun:
    """A baseline's plan (see :mod:`riskplan.methods`); the problem compiled with two moments
    gives the moment planner's starting points, so the methods start from the same places."""
    from riskplan.compile.cache import compiled
    from riskplan.methods import NOT_CERTIFIED
    from riskplan.methods.planner import solve_baseline
    from riskplan.report.solution import solution_document

    compiling = time.perf_counter()
    system, cache_hit = compiled(problem.with_bound("cantelli"), use_cache)
    timings = {"parse": problem.parse_seconds, "compile": time.perf_counter() - compiling}
    result = solve_baseline(problem, options.method, system, options.starts, options.seed, options.scenarios,
                            options.jobs, options.verbose, options.max_iter, progress)
    timings.update(nlp_build=result.timings["nlp_build"], solve=result.timings["solve"],
                   total=time.perf_counter() - started)
    document = solution_document(problem, system, result, timings)
    document["method"] = options.method
    if options.method == "scenario":
        from riskplan.methods import DEFAULT_SCENARIOS

        document["scenarios"] = options.scenarios or DEFAULT_SCENARIOS
    document["certified"] = False
    document["certification"] = {c.name: NOT_CERTIFIED[options.method] for c in problem.constraints}
    document["nlp"].pop("moments", None)
    document["warnings"] = [f"the {options.method} method certifies nothing for the true system: run riskplan "
                            "verify to measure the plan's risks"]
    document["compile_cache"] = "hit" if cache_hit else ("miss" if use_cache else "off")
    return SolveRun(problem, system, result, document)


def with_options(problem: Problem, options: SolveOptions) -> Problem:
    """``problem`` with the solve's ``bound`` and ``order`` in place of the file's."""
    from riskplan.errors import InputError

    if options.bound is not None:
        problem = problem.with_bound(options.bound)  # type: ignore[assignment]
    order = options.order
    if order is not None:
        if not any(c.bound == "moments" for c in problem.constraints):
            raise InputError("--order sets the moments bound's order, and no constraint here uses it",
                             hint="add --bound moments (or write bound: moments in the file)")
        problem = problem.with_constraints(lambda c: _ordered(c, order))
    return problem


def _ordered(c: Any, order: int | str) -> Any:
    return dataclasses.replace(c, order=order) if c.bound == "moments" else c


def _compiled(problem: Problem, options: SolveOptions, use_cache: bool, max_basis: int | None = None):
    from riskplan.compile.cache import compiled

    system, cache_hit = compiled(problem, use_cache, max_basis)
    if options.bound is not None:  # the bound is not part of the compiled moments (nor of the cache key)
        system = dataclasses.replace(system, constraints=[dataclasses.replace(c, bound=options.bound)
                                                          for c in system.constraints])
    return system, cache_hit


def _with_more_moments(problem: Problem, system: Any, options: SolveOptions, use_cache: bool,
                       progress: Callable[[str], None] | None, solved: tuple[Any, Any, Any]):
    """Where the moments of q order auto took certified no plan, the problem at the next order (see
    :func:`riskplan.solve.loworder.more_moments`): (problem, system, what _solved returns,
    what happened), the problem with the next order where its plan is certified."""
    from riskplan.solve.loworder import more_moments

    tried = more_moments(problem, system, lambda p, budget: _compiled(p, options, use_cache, budget)[0],
                         lambda p, s: _solved(p, s, options, use_cache, progress,
                                              handed_over=solved[0].handover is not None),
                         progress or (lambda _msg: None))
    if tried is None:
        return problem, system, solved, None
    more, raised = tried
    return (*raised, more) if more.used else (problem, system, solved, more)


def _solved(problem: Problem, system: Any, options: SolveOptions, use_cache: bool,
            progress: Callable[[str], None] | None, handed_over: bool = False):
    """The planner's result, on a long horizon from a coarse plan (see
    :mod:`riskplan.solve.coarse`; from the ordinary starts when there is none or the solve from
    it is not certified); with moments bounds above two moments, the plan at order 4 (or 2)
    where a start failed, or first where the full orders are large (see
    :mod:`riskplan.solve.loworder`). In
    multiple shooting, ``handed_over`` (the problem with fewer moments of q was) goes to
    single shooting's starts at once (see :mod:`riskplan.solve.handover`)."""
    from riskplan.solve import solve
    from riskplan.solve.coarse import applies, coarse_start
    from riskplan.solve.handover import hand_over

    def run(system: Any, guess: Any = None, transcription: str = options.transcription, label: str = "coarse plan",
            max_iter: int = options.max_iter, going_on: bool = True, full: frozenset[int] = frozenset()):
        return solve(system, transcription, verbose=options.verbose, progress=progress, max_iter=max_iter,
                     starts=options.starts, seed=options.seed, jobs=options.jobs, guess=guess, label=label,
                     going_on=going_on, full=full)

    def usual(system: Any):
        """From the usual starts; in multiple shooting, where it certifies none, single
        shooting's (:mod:`riskplan.solve.handover`)."""
        if options.transcription != "multiple":
            return run(system), None
        first = None if handed_over else run(system, going_on=False)
        return hand_over(first, lambda **kw: run(system, **kw), say)

    say = progress or (lambda _msg: None)
    coarse, low = None, None
    if applies(problem.steps, options.coarse):
        coarse = coarse_start(problem, _coarse_solver(options, use_cache, progress), say)
    if coarse is not None and coarse.controls is not None:
        result = run(system, coarse.controls)
        if result.status is Status.SOLVED:
            return result, coarse, low
        coarse.used = False
        say("the plan from the coarse horizon's start is not certified: solving from the usual starts")
    result, low = _with_lower_orders(problem, system, options, use_cache, progress, run,
                                     lambda: usual(system), say)
    return result, coarse, low


def _with_lower_orders(problem: Problem, system: Any, options: SolveOptions, use_cache: bool,
                       progress: Callable[[str], None] | None, run: Callable[..., Any], usual: Any,
                       say: Callable[[str], None]):
    """The usual starts' (result, handover) -- a thunk, called only where needed -- and, with
    moments bounds above two moments, the plan at the lower orders (see
    :mod:`riskplan.solve.loworder`): solved first where the full orders are large
    (``lower_first``), else where a usual start failed, and one more start at the full orders.
    Returns (result, the lower orders' start or None)."""
    from riskplan.solve.loworder import BESIDE_CERTIFIED, full_orders_from, low_order_start, lower_first, lowered
    from riskplan.solve.planner import START_ITERATIONS

    def solve_low(lower: Problem, handed_over: bool) -> Any:
        return _solved(lower, _compiled(lower, options, use_cache)[0], options, use_cache, progress,
                       handed_over=handed_over)[0]

    def from_plan(low: Any, max_iter: int, transcription: str = options.transcription) -> Any:
        def again(**kw: Any) -> Any:
            return run(system, low.controls, label=low.label, max_iter=max_iter, transcription=transcription, **kw)
        return full_orders_from(system, low, again, say)

    capped = lowered(problem, system)
    low, again = None, None
    if capped is not None and options.transcription != "multiple" and lower_first(system, capped[1]):
        low = low_order_start(capped, lambda p: solve_low(p, False), say, first=True)
        if low.controls is not None:
            # a start's share, as where it is one more start (tests/assets/moments/tiny_risk_far:
            # with the whole 1000 multiple shooting converged elsewhere, to a plan it could not certify)
            again = from_plan(low, min(options.max_iter, START_ITERATIONS))
            if again.status is Status.SOLVED:
                low.used = True
                return low.kept_as_is(system, again) or again, low
            say(f"the plan from order {capped[1]} is not certified at the full orders: solving from the usual starts")
    result, handover = usual()
    result.handover = handover
    # after a handover, the starts that decide are single shooting's (from the same places)
    if capped is None or (again is None and (handover.every_start if handover is not None else
                                             all(s["certified"] for s in result.starts))):
        return result, low
    if low is None:
        say(f"a start failed at the full orders of the moments bound: one more from the plan at order {capped[1]}")
        # the lower orders solved as any problem is, so that from order 6 or 8 the plan at
        # order 4 has had its own order-2 start where one of its starts failed
        low = low_order_start(capped, lambda p: solve_low(p, handover is not None), say)
    if low.controls is not None:
        if again is None:
            # one more start: a start's share of the iterations (less where a usual start is certified)
            share = min(options.max_iter, START_ITERATIONS if not any(s["certified"] for s in result.starts)
                        else BESIDE_CERTIFIED)
            # after a handover in single shooting too (multiple shooting from a plan took 783 s
            # on scaled_thrust's 8,362 variables for single shooting's 9 s)
            within = "single" if handover is not None else options.transcription
            again = from_plan(low, share, within)
        result = low.combined(result, again)
        result = low.kept_as_is(system, result) or result
        result.handover = handover
    return result, low


def _coarse_solver(options: SolveOptions, use_cache: bool, progress: Callable[[str], None] | None):
    """How the coarse problem is solved: as any problem is (with its lower orders' start
    where a start fails), in the transcription auto picks for it."""
    auto = dataclasses.replace(options, transcription="auto")
    return lambda p: _solved(p, _compiled(p, auto, use_cache)[0], auto, use_cache, progress)[0]


def _as_planned(problem: Problem, solution: dict[str, Any]) -> Problem:
    """``problem`` with each constraint's bound as the plan was certified with (``solve
    --bound`` may have replaced the file's): the report names it, and VP's unimodality test
    runs only where VP was used."""
    check = solution.get("bound_check")
    if not isinstance(check, dict):
        return problem

    def planned(c: Any) -> Any:
        entry = check.get(c.name)
        used = entry.get("bound") if isinstance(entry, dict) else None
        return dataclasses.replace(c, bound=used) if used in BOUNDS and used != c.bound else c

    return problem.with_constraints(planned)


def _steps_from_bounds(problem: Problem, solution: dict[str, Any]) -> dict[str, int]:
    """Binding steps of a solution that carries no ``bound_check``: from ``risk_bounds``."""
    bounds = (solution.get("risk_bounds") or {}).get("obstacles") or {}
    steps = {}
    for o in problem.obstacles:
        values = bounds.get(o.name)
        steps[o.name] = int(max(range(len(values)), key=lambda r: values[r])) + 1 if values else problem.steps
    if problem.goal is not None:
        steps[problem.goal.name] = problem.steps
    return steps


def write_solve_outputs(run: SolveRun, output: str | None, csv_path: str | None) -> SolveRun:
    """Write the solution JSON (and CSV), never replacing a solved file with a failed one.
    ``output`` or ``csv_path`` '-' means stdout (the caller prints it; not both)."""
    from riskplan.report.files import failed_path, is_solved_csv, is_solved_file, write_atomic, write_json
    from riskplan.report.trajectory import trajectory_csv

    interrupts.check()  # Ctrl-C during the solve, if CasADi absorbed it: write nothing
    solved = run.document["status"] == Status.SOLVED
    if output != "-":
        target = Path(output) if output else Path(f"{Path(run.problem.file).stem}.solution.json")
        if not solved and target.exists() and is_solved_file(target):
            target = failed_path(target)
            run.notes.append(f"kept the solved result in place; wrote this run to {target}")
        write_json(target, run.document)
        run.written.append(str(target))
    if csv_path:
        status = None if solved else str(run.document["status"])
        run.csv = trajectory_csv(run.problem, run.system, run.result.controls, run.document["risk_bounds"], status)
        if csv_path != "-":
            target_csv = Path(csv_path)
            if not solved and is_solved_csv(target_csv):
                target_csv = target_csv.with_name(target_csv.stem + ".failed" + target_csv.suffix)
                run.notes.append(f"kept the solved plan's CSV in place; wrote this run's to {target_csv}")
            write_atomic(target_csv, run.csv)
            run.written.append(str(target_csv))
        if not solved:
            run.notes.append(f"the trajectory CSV is that of a plan that is not solved (status column: {status})")
    return run


def raise_for_status(run: SolveRun) -> None:
    status = run.document["status"]
    if status == Status.INFEASIBLE:
        raise InfeasibleError(run.result.message)
    if status == Status.SOLVER_FAILED:
        raise SolverFailure(run.result.message)


def verify_file(problem_path: str | Path, solution_path: str | Path, samples: int, seed: int,
                strict: bool, progress: Callable[[int], None] | None = None) -> dict[str, Any]:
    from riskplan.report.reading import read_json

    problem = load_problem(problem_path)
    return verify_problem(problem, read_json(solution_path), samples, seed, strict, progress, str(solution_path))


def verify_problem(problem: Problem, solution: Any, samples: int, seed: int, strict: bool,
                   progress: Callable[[int], None] | None = None, source: str = "<solution>",
                   scheduler: str | None = None) -> dict[str, Any]:
    """Monte Carlo of the plan in ``solution`` (a document with ``controls``), judged; on Dask
    with a ``scheduler`` address (see :mod:`riskplan.verify.distributed`)."""
    from riskplan.report.reading import check_solution, controls_array
    from riskplan.verify.judge import judge
    from riskplan.verify.montecarlo import simulate

    solution = check_solution(solution, problem, source)
    problem = _as_planned(problem, solution)
    controls = controls_array(solution, problem)
    if scheduler is not None:
        from riskplan.verify.distributed import open_scheduler

        with open_scheduler(scheduler) as cluster:
            counts, _ = simulate(problem, controls, samples, seed, progress=progress, scheduler=cluster)
    else:
        counts, _ = simulate(problem, controls, samples, seed, progress=progress)
    report = judge(problem, counts, solution, seed, strict)
    warnings = report.setdefault("warnings", [])
    if solution.get("_sha_mismatch"):
        warnings.append("the solution was computed for a different version of this problem file")
    from riskplan.verify.unimodality import binding_steps, dip_tests

    steps = (binding_steps(solution["bound_check"]) if isinstance(solution.get("bound_check"), dict)
             else _steps_from_bounds(problem, solution))
    unimodality = dip_tests(problem, controls, steps, seed=seed)
    if unimodality:
        report["unimodality"] = [r.to_json() for r in unimodality]
        warnings += [r.warning() for r in unimodality if r.rejected]
    return report
