"""One start's main solve: in the program as built and, where a transcription has them, in
its fallback variables (first where it says so), certified, and polished once about the
plan where the certificate misses by a hair or IPOPT stalled at a certified plan."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from riskplan.compile.model import CompiledSystem
from riskplan.nlp.transcription import Program, build
from riskplan.solve.certify import Certification, certify
from riskplan.solve.continuation import continued
from riskplan.solve.ipopt import STATUS_MAP, Attempt, Solvers, make_solver, run_solver, solve_program
from riskplan.solve.starts import Start
from riskplan.solve.usable import lowered, usable_orders
from riskplan.status import Status


def solve_from(system: CompiledSystem, transcription: str, program: Program, solvers: Solvers, start: Start,
               verbose: bool, max_iter: int, fallback_share: int):
    """The main solve from one start (``solvers``' iterations as built, ``fallback_share`` in
    the fallback variables), certified, and polished once about the plan with a
    wider margin (exact Hessians from its first iteration: aerial's polish 37 -> 7-10
    iterations) when IPOPT's point misses a bound by a hair (or moved far from the centre),
    or where the certification could use fewer moments of q than a constraint's order, with
    that constraint at the order it could (:mod:`riskplan.solve.usable`)."""
    timings: dict[str, float] = {"nlp_build": 0.0, "solve": 0.0}
    controls = start.controls
    assert controls is not None
    fallback = program.method.fallback(system)

    def as_built() -> tuple[Attempt, Program, Certification | None]:
        built = solvers.built
        attempt = solvers.solve(program.start(system, controls))
        timings["nlp_build"] += solvers.built - built
        timings["solve"] += attempt.seconds
        return attempt, program, certified(system, attempt, timings)

    def in_fallback() -> tuple[Attempt, Program, Certification | None]:
        return continued(system, controls, fallback_share, lambda s, g, n, r: (
            main_solve(s, transcription, g, verbose, n, timings, variables=fallback, risks=r, full=program.full)))

    # the program as built with the solvers' iterations, the fallback (if any) with its share
    tries: list[tuple[Callable[[], Any], str | None]] = [(as_built, None)]
    if fallback is not None:
        other = (in_fallback, fallback)
        tries = [other, *tries] if program.method.fallback_first(system) else [*tries, other]
    (attempt, program, cert), variables, solved = _first_converged(tries)
    if not solved and fallback is not None:
        return attempt, program.size, cert, timings
    # each constraint that the certification could bound only with fewer moments at the order
    # it could (riskplan.solve.usable): also where IPOPT stopped, as it may while it aims at a
    # bound the certification does not give
    short = cert is not None and not cert.certified
    orders = usable_orders(cert) if short else {}
    if short and solved and not orders and variables is None and missed_by_error(cert):
        again, cert_again = widened_warm(system, transcription, program, attempt, cert, verbose, timings)
        if cert_again is not None and cert_again.certified:
            return again, program.size, cert_again, timings
    if short and (solved or orders):
        again, program_again, cert_again = main_solve(lowered(cert.system, orders) if orders else cert.system,
                                                      transcription, attempt.controls, verbose, max_iter, timings,
                                                      widen=cert.widen_to_cover(), variables=variables, near=True,
                                                      full=program.full)
        again.iterations += attempt.iterations
        if cert_again is not None and cert_again.certified:
            return again, program_again.size, cert_again, timings
    elif cert is not None and cert.certified and attempt.solver_status in STALLED:
        # IPOPT could not make a step at a certified plan (often optimal to a hair): once more about
        # it (unicycle_two_posts: two of four starts stopped so at 24.079, converged from there)
        again, program_again, cert_again = main_solve(cert.system, transcription, attempt.controls, verbose,
                                                      max_iter, timings, variables=variables, full=program.full)
        again.iterations += attempt.iterations
        if cert_again is not None and STATUS_MAP.get(again.solver_status) is Status.SOLVED:
            # a converged plan that misses by its error is widened as any (tiny_pole: from a plan
            # stalled at 16.6397, converged at 16.5847 with the pole at 1.001e-5); never traded
            # for the certified plan IPOPT stalled at
            if not cert_again.certified and missed_by_error(cert_again):
                warm, cert_warm = widened_warm(cert.system, transcription, program_again, again, cert_again,
                                               verbose, timings, variables)
                if warm is not None and cert_warm is not None and cert_warm.certified:
                    return warm, program_again.size, cert_warm, timings
            if cert_again.certified:
                return again, program_again.size, cert_again, timings
    return attempt, program.size, cert, timings


def _first_converged(tries: list[tuple[Callable[[], Any], str | None]]) -> tuple[Any, str | None, bool]:
    """Run ``tries`` (a solve returning (attempt, program, certification), and its variables)
    until one converges: (its outcome, its variables, True), else (the first's outcome,
    its variables, False), the attempt's iterations counting every try's."""
    spent, first = 0, None
    for run, variables in tries:
        outcome = run()
        outcome[0].iterations += spent
        spent = outcome[0].iterations
        if STATUS_MAP.get(outcome[0].solver_status) is Status.SOLVED:
            return outcome, variables, True
        first = first or (outcome, variables)
    assert first is not None
    first[0][0].iterations = spent
    return first[0], first[1], False


#: the warm re-solve's margin: at least this many times the one the plan missed by its error,
#: and its iterations (a few Newton steps where it works)
WARM_FLOOR, WARM_ITERATIONS = 2.0, 100
#: the margins tried, as multiples of the one that covers the error, until one converges:
#: IPOPT's convergence from the plan's multipliers is erratic in the margin (gusty_posts, from
#: one iterate: widen 8.4 converged in 45 iterations, 8.4307 and 12.65 not in 100, 10 in 23)
WARM_WIDER = (1.0, 1.2, 1.5, 2.0)


def missed_by_error(cert: Certification) -> bool:
    """Every bound as computed is within its risk (only their error estimates put some over)."""
    return all(bool(np.all(c.values <= c.risk)) for c in cert.constraints)


def widened_warm(system: CompiledSystem, transcription: str, program: Program, attempt: Attempt,
                 cert: Certification, verbose: bool, timings: dict[str, float],
                 variables: str | None = None) -> tuple[Attempt | None, Certification | None]:
    """Where a converged plan misses a bound by its error estimate: the same program built again
    about the same controls (so its variables are scaled alike) with the margin below each
    risk widened just to cover that error, solved from the plan's iterate and multipliers with
    exact Hessians, and certified. gusty_posts (posts at risk 1e-4, a lognormal gust 350 km
    out) converged at 17.0318 with the posts 0.1% over with their errors; from the plan alone,
    with no multipliers, IPOPT's first Newton step left the feasible region (objective 5.1,
    violation 0.77) and never came back, at the widened margin and at the margin of the plan
    itself; from its multipliers, certified at 17.0807 in 12 iterations. Where IPOPT does not
    converge there, or converges short of a certificate, the next of WARM_WIDER's margins is
    tried. ``program`` was built about ``system`` in ``variables``. (None, None) where the
    program cannot take them; (the first converged attempt, its certification) where none
    certifies."""
    if program.guess is None or attempt.x is None or attempt.lam_g is None or attempt.lam_x is None:
        return None, None
    again: Attempt | None = None
    kept: tuple[Attempt | None, Certification | None] = (None, None)
    spent = attempt.iterations
    for factor in WARM_WIDER:
        started = time.perf_counter()
        widen = factor * cert.widen_to_cover(WARM_FLOOR)
        widened = build(system, transcription, program.guess, widen=widen, variables=variables, full=program.full)
        if len(widened.x0) != len(attempt.x) or len(widened.lbg) != len(attempt.lam_g):
            return None, None
        solver, _ = make_solver(widened, verbose, WARM_ITERATIONS, hessian="exact", warm=True)
        timings["nlp_build"] += time.perf_counter() - started
        again = run_solver(solver, widened, attempt.x, attempt.lam_x, attempt.lam_g)
        timings["solve"] += again.seconds
        spent += again.iterations
        again.iterations = spent
        if STATUS_MAP.get(again.solver_status) is Status.SOLVED:
            checked = certified(system, again, timings)
            if checked is not None and checked.certified:
                return again, checked
            kept = kept if kept[1] is not None else (again, checked)
    return kept if kept[1] is not None else (again, None)


#: IPOPT statuses after which a start is solved once more from where it stopped
STALLED = ("Error_In_Step_Computation", "Restoration_Failed", "Search_Direction_Becomes_Too_Small")


def certified(system: CompiledSystem, attempt: Attempt, timings: dict[str, float]) -> Certification | None:
    if not np.all(np.isfinite(attempt.controls)):
        return None
    started = time.perf_counter()
    cert = certify(system, attempt.controls)
    timings["certify"] = timings.get("certify", 0.0) + time.perf_counter() - started
    return cert


def main_solve(system: CompiledSystem, transcription: str, guess: np.ndarray, verbose: bool, max_iter: int,
               timings: dict[str, float], widen: float = 1.0, variables: str | None = None, risks: Any = None,
               near: bool = False, full: frozenset[int] = frozenset()):
    """Build and solve the full NLP from ``guess`` (``near`` a solution) in ``variables`` and at
    ``risks`` by constraint, if given, with full certificates on ``full``; certify the result
    (None if not finite)."""
    started = time.perf_counter()
    program = build(system, transcription, guess, widen=widen, variables=variables, risks=risks, full=full)
    timings["nlp_build"] += time.perf_counter() - started
    attempt, build_seconds = solve_program(program, verbose, max_iter, near)
    timings["nlp_build"] += build_seconds
    timings["solve"] += attempt.seconds
    return attempt, program, certified(system, attempt, timings)
