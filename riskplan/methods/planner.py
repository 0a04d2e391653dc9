"""A baseline's solve: its program from the moment planner's starting points (the same
homotopy starts and random ones, so the methods are compared from the same places), the
cheapest plan whose own constraints hold, and a status that says only that."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from riskplan.methods import DEFAULT_SCENARIOS, program_builder
from riskplan.methods.base import FEASIBILITY_TOLERANCE, BaselineProgram
from riskplan.parallel import run_indexed
from riskplan.solve.ipopt import STATUS_MAP, Attempt, ipopt_options, run_solver
from riskplan.solve.planner import SolveResult, shared_starts
from riskplan.solve.search import clip_to_bounds
from riskplan.solve.starts import realized
from riskplan.spec.problem import Problem
from riskplan.status import Status


@dataclass
class _Tried:
    index: int
    label: str
    attempt: Attempt
    violation: float
    seconds: float

    @property
    def holds(self) -> bool:
        return STATUS_MAP.get(self.attempt.solver_status) is Status.SOLVED and self.violation <= FEASIBILITY_TOLERANCE

    def summary(self) -> dict[str, Any]:
        objective = self.attempt.objective
        return {"index": self.index, "label": self.label,
                "objective": float(objective) if np.isfinite(objective) else None,
                "certified": False, "constraints_hold": self.holds,
                "solver_status": self.attempt.solver_status, "iterations": self.attempt.iterations,
                "seconds": round(self.seconds, 4)}


def _solver(program: BaselineProgram, verbose: bool, max_iter: int) -> Any:
    options = ipopt_options(verbose, max_iter)
    # the scenario rows are linear in thousands of slacks: the adaptive barrier took 92
    # iterations on aerial.yaml where the monotone one took 444
    options["ipopt.mu_strategy"] = "adaptive"
    # IPOPT relaxes every bound by 1e-8 of its size; the scenario's CVaR rows multiply the
    # slacks' share of it by 1/(N risk), which let 100 slacks at -1e-8 admit scenarios
    # 6e-6 inside an obstacle at a risk of 0.1/60 (aerial with mission_risk)
    options["ipopt.bound_relax_factor"] = 0.0
    return ca.nlpsol("baseline", "ipopt", {"x": program.x, "f": program.f, "g": program.g}, options)


def solve_baseline(problem: Problem, method: str, system: Any, starts: int | None = None, seed: int = 0,
                   scenarios: int | None = None, jobs: int | None = None, verbose: bool = False,
                   max_iter: int = 1000,
                   progress: Callable[[str], None] | None = None) -> SolveResult:
    """Plan with baseline ``method`` from the moment planner's starting points (``system``, the
    problem compiled with two moments, makes them), in up to ``jobs`` processes (the plan does
    not depend on it). The result is never certified."""
    say = progress or (lambda _msg: None)
    say(f"building the {method} program")
    started = time.perf_counter()
    program = program_builder(method)(problem, scenarios=scenarios or DEFAULT_SCENARIOS, seed=seed)
    solver = _solver(program, verbose, max_iter)
    built = time.perf_counter() - started
    guess, points = shared_starts(system, starts, seed, verbose)

    def run(index: int) -> _Tried:
        began = time.perf_counter()
        start = realized(system, guess, points[index], verbose).controls
        assert start is not None  # realized always makes them
        controls = clip_to_bounds(system, start)
        x0 = program.x0(controls)
        attempt = run_solver(solver, program, x0)
        assert attempt.x is not None
        return _Tried(index, points[index].label, attempt, program.violation(attempt.x, x0),
                      time.perf_counter() - began)

    say(f"solving ({method})")
    tried = run_indexed(run, len(points), jobs, say, "start", lambda i: points[i].label)
    return _result(problem, method, program, tried, {"nlp_build": built, "solve": sum(t.seconds for t in tried)})


def _result(problem: Problem, method: str, program: BaselineProgram, tried: list[_Tried],
            timings: dict[str, float]) -> SolveResult:
    holding = [t for t in tried if t.holds]
    if holding:
        best = min(holding, key=lambda t: (t.attempt.objective, t.index))
        status = Status.SOLVED
        message = (f"solved with the {method} method: its own constraints hold; nothing is certified for the "
                   "true system (run riskplan verify)")
    else:
        best = min(tried, key=lambda t: (t.violation, t.index))
        feasible = best.violation <= FEASIBILITY_TOLERANCE
        status = Status.SOLVER_FAILED if feasible else Status.INFEASIBLE
        message = (f"the {method} method found no plan whose own constraints hold (largest violation "
                   f"{best.violation:.3g} of the row's size, IPOPT: {best.attempt.solver_status})"
                   if not feasible else f"the {method} solve did not converge (IPOPT: {best.attempt.solver_status})")
    assert best.attempt.x is not None
    estimates = program.estimate(best.attempt.x)
    v, g = program.x.numel(), program.g.numel()
    return SolveResult(status=status, solver_status=best.attempt.solver_status, controls=best.attempt.controls,
                       objective=best.attempt.objective, iterations=best.attempt.iterations,
                       transcription="single", variables=v, constraints=g, risk_bounds=estimates,
                       timings=timings, message=message, starts=[t.summary() for t in tried], start=best.index)
