"""The full certificate where the one-square one falls short.

The main solve bounds each moments-bound row by the one-square certificate h(q)^2
(:mod:`riskplan.nlp.extras`): cheap and valid, and equal to the best bound from the moments
when every node of q's canonical representation but 0 is positive. Where the worst-case
distribution puts mass below 0 it is weaker (underwater_feasible's goal at order 8: 0.1
where the best bound at the same plan is 0.085), and the plan pays for the difference. So
once a plan is certified, every constraint with a step whose one-square value is near its
risk while the best bound there is lower is given the full certificate of
:mod:`riskplan.bounds.squares` (g = A^2 + B^2, g - 1 = C^2 + D^2 + (-q)(E^2 + F^2)), started
at the best g, and the NLP is solved once more from the plan with exact Hessians and a
monotone barrier from mu = 1e-3 (a near start: 8-26 iterations on underwater_feasible,
against 8-36 with the adaptive one). Its plan replaces the first only if it is certified and
cheaper.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from riskplan.solve.certify import Certification, certify
from riskplan.solve.fromstart import missed_by_error
from riskplan.solve.ipopt import STATUS_MAP, Attempt, make_solver, run_solver
from riskplan.status import Status

#: the margin below each risk, in multiples of the main solve's: the certification's error
#: terms sum_j |g_j| err_j grow with the full certificate's coefficients (underwater_feasible's
#: goal at order 8: 2e-7 over a margin of 1.3e-7)
WIDEN = 10.0
#: a step is near its risk when its one-square value is at least this share of it ...
NEAR_RISK = 0.9
#: ... and the full certificate is tried when the best bound there is below this share of
#: the one-square value
SHORTFALL = 0.99


@dataclass
class Refinement:
    """What the solve with full certificates did."""

    constraints: list[str]
    objective_before: float
    objective: float | None
    status: str
    iterations: int
    seconds: float
    used: bool

    def to_json(self) -> dict[str, Any]:
        return {"constraints": self.constraints, "objective_before": self.objective_before,
                "objective": self.objective, "solver_status": self.status, "iterations": self.iterations,
                "seconds": round(self.seconds, 4), "used": self.used}


def short_constraints(cert: Certification) -> frozenset[int]:
    """The moments-bound constraints (indices) at some step of which the one-square
    certificate is near the risk while the best bound is lower."""
    from riskplan.bounds.moments import normalized, one_square_coefficients

    out = set()
    for ci, c in enumerate(cert.constraints):
        for r, certificate in enumerate(c.certificates or []):
            if certificate is None:
                continue
            mu, _ = normalized(certificate.moments)
            one_square = one_square_coefficients(mu)[1]
            if one_square >= NEAR_RISK * c.risk and falls_short(c, r, one_square):
                out.add(ci)
                break
    return frozenset(out)


def falls_short(c: Any, r: int, one_square: float) -> bool:
    """At row ``r`` of the certified constraint ``c``: the best bound, from every moment of q of
    its order, is below SHORTFALL of the one-square value. Where the certification could use
    fewer moments there (their errors: see riskplan.solve.certify), the full certificate's rows
    would aim at a bound it cannot give: aerial's goal at order 8, certified with six moments,
    whose solve with the full certificate stalled at a dual infeasibility of 1e-4 and ended in
    restoration (4.5-8 s; its plan was not certified, the goal bounded at 0.122 with six)."""
    certificate = (c.certificates or [None] * len(c.steps))[r]
    return (certificate is not None and len(certificate.moments) == c.order + 1
            and bool(c.values[r] <= SHORTFALL * one_square))


def refine(attempt: Attempt, cert: Certification, transcription: str, verbose: bool, max_iter: int,
           timings: dict[str, float], say: Callable[[str], None],
           full: frozenset[int] = frozenset()) -> tuple[Attempt, tuple[int, int], Certification, Refinement] | None:
    """The plan solved again with full certificates on :func:`short_constraints` (with those
    the plan had them on already, ``full``), None when there are none beyond ``full``: its
    attempt, NLP size, certification and what happened."""
    selected = short_constraints(cert)
    if not selected - full:
        return None
    selected = selected | full
    system = cert.system
    names = [system.constraints[ci].name for ci in sorted(selected)]
    say("the full certificate for " + ", ".join(names))
    started = time.perf_counter()
    again, size, checked = _solved(system, transcription, attempt.controls, selected, verbose, max_iter, timings,
                                   widen=WIDEN)
    if (checked is not None and not checked.certified and STATUS_MAP.get(again.solver_status) is Status.SOLVED
            and missed_by_error(checked)):
        # a hair over a risk: once more about this plan with a margin that covers the errors (not
        # where a bound is over as computed: aerial at order 8, whose goal the certification could
        # bound with six moments only at the refined plan, 0.122, ran it again for 1.5-3 s)
        iterations = again.iterations
        again, size, checked = _solved(system, transcription, again.controls, selected, verbose, max_iter, timings,
                                       widen=checked.widen_to_cover())
        again.iterations += iterations
    used = bool(checked is not None and checked.certified and STATUS_MAP.get(again.solver_status) is Status.SOLVED
                and again.objective < attempt.objective)
    summary = Refinement(names, float(attempt.objective), float(again.objective) if np.isfinite(again.objective)
                         else None, again.solver_status, again.iterations, time.perf_counter() - started, used)
    assert checked is not None or not used
    return again, size, checked if checked is not None else cert, summary


def _solved(system: Any, transcription: str, controls: np.ndarray, selected: frozenset[int], verbose: bool,
            max_iter: int, timings: dict[str, float], widen: float = 1.0) -> tuple[Attempt, tuple[int, int],
                                                                                  Certification | None]:
    from riskplan.nlp.transcription import build

    started = time.perf_counter()
    program = build(system, transcription, controls, full=selected, widen=widen)
    solver, _ = make_solver(program, verbose, max_iter, hessian="exact", near=True)
    timings["nlp_build"] += time.perf_counter() - started
    attempt = run_solver(solver, program, program.x0)
    timings["solve"] += attempt.seconds
    if not np.all(np.isfinite(attempt.controls)):
        return attempt, program.size, None
    certifying = time.perf_counter()
    checked = certify(system, attempt.controls)
    timings["certify"] = timings.get("certify", 0.0) + time.perf_counter() - certifying
    return attempt, program.size, checked
