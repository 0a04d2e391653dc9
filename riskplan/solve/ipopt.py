"""IPOPT through CasADi: options, solver construction, one run, and its status mapped to
riskplan's (``STATUS_MAP``)."""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from riskplan import interrupts
from riskplan.nlp.transcription import Program
from riskplan.status import Status

#: IPOPT's return statuses mapped to riskplan's
STATUS_MAP = {
    "Solve_Succeeded": Status.SOLVED,
    "Solved_To_Acceptable_Level": Status.SOLVED,
    "Feasible_Point_Found": Status.SOLVED,
    "Infeasible_Problem_Detected": Status.INFEASIBLE,
    "Maximum_Iterations_Exceeded": Status.SOLVER_FAILED,
    "Maximum_CpuTime_Exceeded": Status.SOLVER_FAILED,
    "Restoration_Failed": Status.SOLVER_FAILED,
    "Error_In_Step_Computation": Status.SOLVER_FAILED,
    "Search_Direction_Becomes_Too_Small": Status.SOLVER_FAILED,
    "Diverging_Iterates": Status.SOLVER_FAILED,
    "Invalid_Number_Detected": Status.SOLVER_FAILED,
    "User_Requested_Stop": Status.SOLVER_FAILED,
    "Not_Enough_Degrees_Of_Freedom": Status.SOLVER_FAILED,
    "Invalid_Problem_Definition": Status.SOLVER_FAILED,
    "Insufficient_Memory": Status.SOLVER_FAILED,
    "Internal_Error": Status.SOLVER_FAILED,
}


#: single shooting runs L-BFGS for at most this many iterations before IPOPT continues
#: from the last iterate with exact Hessians (see :func:`solve_program`)
LBFGS_ITERATIONS = 30
#: ... and continues cold (see :class:`Solvers`) where the last iterate's constraint violation
#: is above ``FAR`` (the rows are risks, normalized moments and defects: of order 1 at most
#: when nearly feasible) or its dual infeasibility above ``FAR_DUAL``
FAR = 1.0
FAR_DUAL = 100.0


@dataclass
class Attempt:
    controls: np.ndarray
    objective: float
    solver_status: str
    iterations: int
    seconds: float
    x: np.ndarray | None = None
    lam_x: np.ndarray | None = None
    lam_g: np.ndarray | None = None
    violation: float = 0.0   # the last iterate's constraint violation (IPOPT's inf_pr)
    stationarity: float = 0.0  # and its dual infeasibility (IPOPT's inf_du)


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
        # the scaled KKT error; at 1e-6 the shipped problems' controls agree with a 1e-8
        # solve to 1e-6 and their costs to 1e-10 (relative), in fewer iterations
        "ipopt.tol": 1e-6,
        "ipopt.constr_viol_tol": 1e-8,
    }


#: continuing from a near-optimal iterate: keep it and its multipliers where they are
WARM_START = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-6,
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_bound_frac": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_frac": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
}


#: from a start near the plan, with exact Hessians: a monotone barrier from a small mu. Measured
#: on underwater_feasible from its T = 10 plan, multiple shooting: 13 iterations at T = 320
#: (6.3 s) against 29 with the adaptive barrier (17.5 s); 11-15 at every T from 40 to 320.
NEAR = {"ipopt.mu_strategy": "monotone", "ipopt.mu_init": 1e-3}


def _one_blas_thread() -> None:
    """IPOPT's linear solver (MUMPS) calls the OpenBLAS bundled with CasADi, which is loaded
    with the IPOPT plugin at the first solve and by default keeps a spinning thread per core:
    on the multiple-shooting KKT systems here it burns a second core (1.9 s of system time in
    a 3.4 s solve) for no gain in wall time. One thread, unless the user says otherwise; set
    before the first solver is made (the variable is read when the plugin loads)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


class _Progress(ca.Callback):
    """IPOPT's iterations reported as (iteration, objective, constraint violation), at most
    every ``every`` seconds."""

    def __init__(self, program: Program, report: Callable[[int, float, float], None], every: float = 0.2):
        ca.Callback.__init__(self)
        self.nx, self.ng = int(program.x.numel()), int(program.g.numel())
        self.lbg, self.ubg = np.asarray(program.lbg, float), np.asarray(program.ubg, float)
        self.report, self.every = report, every
        self.iteration, self.last = 0, 0.0
        self.construct("progress", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        """Returns 1 (IPOPT stops: User_Requested_Stop, which run_solver raises as
        KeyboardInterrupt) once Ctrl-C came: also where it lands inside this call, which CasADi
        would otherwise report with a traceback and carry on from."""
        try:
            return [1] if interrupts.pending() else self._report(arg)
        except BaseException:   # KeyboardInterrupt, or a SystemError wrapping it in a conversion
            if interrupts.pending():
                return [1]
            raise

    def _report(self, arg):
        self.iteration += 1
        now = time.perf_counter()
        if now - self.last >= self.every:
            self.last = now
            g = np.asarray(arg[2], dtype=float).ravel()
            violation = float(np.max(np.concatenate([[0.0], self.lbg - g, g - self.ubg]))) if g.size else 0.0
            self.report(self.iteration, float(arg[1]), violation)
        return [0]


def make_solver(program: Program, verbose: bool = False, max_iter: int = 1000,
                hessian: str | None = None, warm: bool = False,
                progress: Callable[[int, float, float], None] | None = None, near: bool = False) -> tuple[Any, float]:
    """Single shooting: few variables, a deep graph: L-BFGS by default (exact Hessians cost
    more to build than they save on most problems). Multiple shooting: many variables, a
    shallow graph: the exact Hessian, on the MX graph (expanding it to SX costs seconds to
    build). ``hessian`` ('exact' or 'limited-memory') overrides the choice."""
    started = time.perf_counter()
    _one_blas_thread()
    nlp = {"x": program.x, "f": program.f, "g": program.g}
    options = ipopt_options(verbose, max_iter)
    options["ipopt.constr_viol_tol"] = program.constraint_tolerance
    if hessian is None:
        # also for the deterministic twin (phase 1): its exact Hessian, nested T deep, took
        # 3.4 s to build at T = 160 and its first step jumped to a worse minimum
        hessian = program.method.hessian
    if hessian != "exact":
        options["ipopt.hessian_approximation"] = hessian
    options.update(program.method.ipopt_options())
    if near and hessian == "exact":
        options.update(NEAR)
    if program.jac_g is not None:
        options["jac_g"] = program.jac_g
    hess_lag = program.exact_hessian() if hessian == "exact" else None
    if hess_lag is not None:
        options["hess_lag"] = hess_lag
    if warm:
        options.update(WARM_START)
    callback = None
    if progress is not None:
        callback = _Progress(program, progress)
        options["iteration_callback"] = callback
    solver: Any = ca.nlpsol("riskplan", "ipopt", nlp, options)
    if callback is not None:
        solver = _WithCallback(solver, callback)
    return solver, time.perf_counter() - started


@dataclass
class _WithCallback:
    """A solver and its iteration callback, which must live as long as the solver."""

    solver: Any
    callback: Any

    def __call__(self, **kwargs: Any) -> Any:
        return self.solver(**kwargs)

    def stats(self) -> dict[str, Any]:
        return self.solver.stats()


class Solvers:
    """A program's IPOPT solvers, built once and run from any number of starts.

    In single shooting, L-BFGS converges in a few dozen iterations on most problems but can
    creep when many constraints are active (aerial: 148 iterations to 1e-6). After
    ``LBFGS_ITERATIONS`` without convergence, IPOPT continues from the last iterate and its
    multipliers with exact Hessians, which finish in a few Newton steps (aerial: 30 + 6).
    Where the last iterate is far from a solution (constraint violation above ``FAR``, as
    when L-BFGS stopped in the restoration phase, or dual infeasibility above ``FAR_DUAL``)
    that warm start (mu = 1e-6, the multipliers kept) sends IPOPT into restoration again and
    again, so it continues with exact Hessians from the iterate alone and IPOPT's usual
    barrier. Measured with the moments bound: aerial's fourth steered start, from a violation
    of 2.4e3, ran 270 iterations without converging and is now certified; at obstacle risk
    0.01 its first, from a dual infeasibility of 9.7e3, the same; walker_drag's two starts
    took 1994 iterations (one certified) and now 157 (both, the cheaper plan 28.3734).
    Aerial's risk-0.05 solve took 10.8 s with these thresholds, 15.5 s with FAR_DUAL = 1e3,
    9.5 s with 10, 14.5 s with every continuation cold. The iteration limit counts both
    runs."""

    def __init__(self, program: Program, verbose: bool = False, max_iter: int = 1000,
                 progress: Callable[[int, float, float], None] | None = None, near: bool = False,
                 exact_first: bool = False):
        self.program, self.verbose, self.max_iter, self.progress = program, verbose, max_iter, progress
        self.near = near
        continues = program.method.continues_with_exact_hessian(program.steps)
        #: exact Hessians from the first iteration where the transcription continues with them
        #: and the start is ``near`` a solution (a lower order's plan: L-BFGS first took 30 + 19
        #: iterations on underwater_feasible at order 8, 3.3 + 3.6 s, exact Hessians 14, 2.9 s)
        self.exact_first = (exact_first or near) and continues
        self.first_limit = min(max_iter, LBFGS_ITERATIONS) if continues and not self.exact_first else max_iter
        self._first: Any = None
        self._exact: Any = None
        self._cold: Any = None
        self.built = 0.0   # seconds spent building solvers

    def prepare(self, exact: bool = False) -> None:
        """Build the solvers now (before worker processes fork and inherit them); the
        exact-Hessian continuation too if ``exact``, else when it is first needed."""
        if self._first is None:
            self._first, seconds = make_solver(self.program, self.verbose, self.first_limit,
                                               hessian="exact" if self.exact_first else None,
                                               progress=self.progress, near=self.near or self.exact_first)
            self.built += seconds
        if exact and self._exact is None and self.first_limit < self.max_iter:
            self._exact, seconds = make_solver(self.program, self.verbose, self.max_iter - self.first_limit,
                                               hessian="exact", warm=True, progress=self.progress)
            self.built += seconds

    def solve(self, x0: np.ndarray) -> Attempt:
        self.prepare()
        attempt = run_solver(self._first, self.program, x0)
        if attempt.solver_status != "Maximum_Iterations_Exceeded" or self.first_limit >= self.max_iter:
            return attempt
        assert attempt.x is not None
        if attempt.violation > FAR or attempt.stationarity > FAR_DUAL:
            if self._cold is None:
                self._cold, seconds = make_solver(self.program, self.verbose, self.max_iter - self.first_limit,
                                                  hessian="exact", progress=self.progress)
                self.built += seconds
            polished = run_solver(self._cold, self.program, attempt.x)
        else:
            self.prepare(exact=True)
            polished = run_solver(self._exact, self.program, attempt.x, attempt.lam_x, attempt.lam_g)
        polished.iterations += attempt.iterations
        polished.seconds += attempt.seconds
        return polished


def solve_program(program: Program, verbose: bool = False, max_iter: int = 1000,
                  near: bool = False) -> tuple[Attempt, float]:
    """One solve of ``program`` from ``program.x0`` (``near`` a solution: with exact Hessians
    from the first iteration); returns (attempt, seconds spent building)."""
    solvers = Solvers(program, verbose, max_iter, exact_first=near)
    attempt = solvers.solve(program.x0)
    return attempt, solvers.built


def run_solver(solver: Any, program: Program, x0: np.ndarray, lam_x0: np.ndarray | None = None,
               lam_g0: np.ndarray | None = None) -> Attempt:
    started = time.perf_counter()
    start: dict[str, Any] = {"x0": x0}
    if lam_x0 is not None:
        start["lam_x0"] = lam_x0
    if lam_g0 is not None:
        start["lam_g0"] = lam_g0
    with stdout_to_stderr(True), interrupts.recording():  # Ctrl-C while IPOPT ran raises at its end
        sol = solver(**start, lbx=program.lbx, ubx=program.ubx, lbg=program.lbg, ubg=program.ubg)
    done = time.perf_counter()
    stats = solver.stats()
    if stats.get("return_status") == "User_Requested_Stop":
        raise KeyboardInterrupt
    x = np.asarray(sol["x"], dtype=float).ravel()
    return Attempt(
        controls=program.controls_of(x),
        objective=float(sol["f"]),
        solver_status=str(stats.get("return_status", "Unknown")),
        iterations=int(stats.get("iter_count", 0)),
        seconds=done - started,
        x=x,
        lam_x=np.asarray(sol["lam_x"], dtype=float).ravel(),
        lam_g=np.asarray(sol["lam_g"], dtype=float).ravel(),
        violation=float((stats.get("iterations") or {}).get("inf_pr", [0.0])[-1]),
        stationarity=float((stats.get("iterations") or {}).get("inf_du", [0.0])[-1]),
    )
