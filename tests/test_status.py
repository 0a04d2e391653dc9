"""The planner's status decision, as a table: IPOPT's word and the certificate together (the
certificate decides; IPOPT's word decides the message, and between infeasible and failed)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PROBLEMS

from riskplan.compile import compile_problem
from riskplan.solve import planner
from riskplan.spec import load_problem
from riskplan.status import Status

SUCCEEDED = ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Feasible_Point_Found")


@pytest.fixture(scope="module")
def system():
    return compile_problem(load_problem(PROBLEMS / "underwater_feasible.yaml"))


@pytest.mark.parametrize("ipopt_status, certified, expected", [
    ("Solve_Succeeded", True, Status.SOLVED),
    ("Solved_To_Acceptable_Level", True, Status.SOLVED),
    ("Feasible_Point_Found", True, Status.SOLVED),
    # where IPOPT stopped short of its own rows (their margin below each risk) at a plan the
    # bound certifies, the plan is solved: the certificate decides, and the message says how
    # IPOPT stopped
    ("Infeasible_Problem_Detected", True, Status.SOLVED),
    ("Restoration_Failed", True, Status.SOLVED),
    ("Maximum_Iterations_Exceeded", True, Status.SOLVED),
    ("Invalid_Number_Detected", True, Status.SOLVED),
    ("Some_Future_Status", True, Status.SOLVED),
    ("Solve_Succeeded", False, Status.INFEASIBLE),              # the certificate is needed
    ("Infeasible_Problem_Detected", False, Status.INFEASIBLE),
    ("Restoration_Failed", False, Status.SOLVER_FAILED),
    ("Some_Future_Status", False, Status.SOLVER_FAILED),        # unknown and not certified: failed
])
def test_status_table(monkeypatch, system, ipopt_status, certified, expected):
    real = planner.Solvers.solve

    def reported(self, x0):
        attempt = real(self, x0)
        attempt.solver_status = ipopt_status
        if not certified:  # a point that misses the goal: stop where the vehicle starts
            attempt.controls = np.zeros_like(attempt.controls)
        return attempt

    monkeypatch.setattr(planner.Solvers, "solve", reported)
    result = planner.solve(system)
    assert result.status is expected, result.message
    assert result.solver_status == ipopt_status
    if expected is Status.SOLVED:
        assert result.message.startswith("solved")
        assert (ipopt_status in result.message) == (ipopt_status not in SUCCEEDED)
    else:
        assert "goal at step(s) 10" in result.message
