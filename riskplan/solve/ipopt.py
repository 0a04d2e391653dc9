"""IPOPT through CasADi: options, solver construction, one run, and its status mapped to
riskplan's (``STATUS_MAP``)."""

from __future__ import annotations

import contextlib
import os
import sys
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from riskplan.errors import INTERRUPTED
from riskplan.nlp.transcription import Program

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


@dataclass
class Attempt:
    controls: np.ndarray
    objective: float
    solver_status: str
    iterations: int
    seconds: float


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
