"""A plan found where one exists: a moments-bound constraint solved at the order its
certification can use (riskplan.solve.usable: the orders found from a certification, the
system with them, the warning, and a vehicle with a heading at risk 0.001 certified only so,
in UTM coordinates and at the origin alike), and a plan the bound certifies reported as
solved however IPOPT stopped (two posts at risk 1e-4 far out with a heavy-tailed gust);
Monte Carlo confirms both."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import ASSETS, PROBLEMS, assert_confirmed

from riskplan import api
from riskplan.bounds.moments import Certificate
from riskplan.compile import compile_problem
from riskplan.solve.usable import fewer_moments, lowered, lowered_warnings, usable_orders
from riskplan.spec import load_problem

HEADING = ASSETS / "moments" / "heading_tiny_risk.yaml"


def _certificate(used: int) -> Certificate:
    return Certificate(np.ones(used + 1), np.ones(used + 1), "one-square")


def _constraint(order: int, used: list[int | None], upper: list[float], risk: float = 0.1) -> SimpleNamespace:
    return SimpleNamespace(order=order, risk=risk, upper=np.array(upper),
                           certificates=[None if u is None else _certificate(u) for u in used])


def test_only_constraints_short_of_their_risk_where_fewer_moments_were_used_are_lowered():
    cert = SimpleNamespace(constraints=[
        _constraint(8, [8, 6, 4], [0.05, 0.2, 0.3]),     # short at two steps: the lowest order there
        _constraint(6, [2, 6], [0.05, 0.2]),             # fewer moments only where within its risk
        _constraint(4, [None, 4], [1.0, 0.2]),           # no certificate at all: nothing to lower to
        _constraint(2, [None, None], [0.5, 0.5]),        # two moments already
    ])
    assert usable_orders(cert) == {0: 4}


def test_a_bound_from_fewer_moments_says_so_at_its_worst_step():
    c = _constraint(4, [4, 2, 4], [0.05, 0.3, 0.2])
    c.steps = [1, 2, 3]
    assert fewer_moments(c, [2, 3]) == ("from 2 of its 4 moments of q at step 2: the error estimate of the others "
                                        "left their Hankel matrix not positive definite")
    assert fewer_moments(c, [3]) is None
    assert fewer_moments(_constraint(2, [None], [0.5]), [1]) is None



def test_the_bound_check_says_how_many_moments_its_binding_step_used_and_the_table_shows_fewer():
    """bound_check's ``moments_used``: the moments of q the binding step's certificate was
    built from; where below the order, the solve table's row says so."""
    from riskplan.report.tables import solve_table
    from riskplan.solve.certify import ConstraintCertificate

    def check(used: list[int]) -> dict:
        return ConstraintCertificate("goal", "goal", "moments", 0.1, [8, 9, 10], np.array([0.02, 0.05, 0.09]),
                                     np.array([0.02, 0.05, 0.09]), np.zeros(3), np.zeros(3), order=8,
                                     certificates=[_certificate(u) for u in used]).to_json()

    assert check([8, 8, 6])["moments_used"] == 6 and check([8, 8, 6])["step"] == 10
    assert check([6, 8, 8])["moments_used"] == 8          # fewer only away from the binding step
    problem = load_problem(ASSETS / "moments" / "point_bimodal.yaml")
    solution = api.solve(problem)
    doc = dict(solution.document)
    assert {v["moments_used"] for v in doc["bound_check"].values()} == {8}
    rendered = str(solve_table(doc, problem).columns[0]._cells)
    assert "used at k=" not in rendered
    doc["bound_check"] = {**doc["bound_check"], "goal": check([8, 8, 6])}
    rendered = str(solve_table(doc, problem).columns[0]._cells)
    assert "goal miss bound (moments, order 8, 6 used at k=10)" in rendered


def test_the_lowered_system_cuts_the_rows_and_keeps_the_rest():
    problem = load_problem(ASSETS / "moments" / "point_bimodal.yaml")
    system = compile_problem(problem)
    i, order = 0, system.constraints[0].order
    assert order == 8, "discs in the plane: order auto takes eight"
    two = lowered(system, {i: 2})
    assert two.constraints[i].order == 2 and two.constraints[i].powers is None
    assert np.array_equal(two.constraints[i].mean, system.constraints[i].mean)
    assert [c.order for j, c in enumerate(two.constraints) if j != i] == \
           [c.order for j, c in enumerate(system.constraints) if j != i]
    four = lowered(system, {i: 4})
    assert four.constraints[i].order == 4 and four.constraints[i].powers.shape[1] == 5
    assert np.array_equal(four.constraints[i].powers, system.constraints[i].powers[:, :5])
    assert np.array_equal(four.constraints[i].powers_mag, system.constraints[i].powers_mag[:, :5])
    assert lowered_warnings(system, system) == []
    (warning,) = lowered_warnings(system, two)
    assert warning.startswith(f"{system.constraints[i].name}: certified with 2 moments of q, not the {order} asked")


def _at_the_origin() -> str:
    text = HEADING.read_text()
    for far, near in (("512000.00", "0.00"), ("512000.04", "0.04"), ("4100000.00", "0.00"), ("4100000.04", "0.04"),
                      ("512001.5", "1.5"), ("512003", "3"), ("4100000.02", "0.02")):
        text = text.replace(far, near)
    assert "5120" not in text and "41000" not in text
    return text


@pytest.mark.slow
def test_a_heading_at_risk_0001_is_certified_with_its_four_moments_and_confirmed():
    """Order auto takes two moments (no plan), then four, and both the post and the goal are
    certified with their four (the goal fell back to two while the heading noise's powers
    were written through cosines: its E[q^4] then carried an error that its Hankel matrix
    could not absorb), in UTM coordinates and at the origin, and Monte Carlo confirms both.
    The certification does not depend on the frame: each plan is certified in the other.
    (IPOPT's starts end at different local optima in the two frames, 13.747 and 13.315, and
    a certified 12.86-12.92 exists; the search is not translation invariant here.)"""
    from riskplan.compile.centre import recentred
    from riskplan.options import SolveOptions
    from riskplan.pipeline import with_options
    from riskplan.solve.certify import certify

    problems = (load_problem(HEADING), api.parse_problem(_at_the_origin(), "heading_origin.yaml"))
    plans = []
    for problem in problems:
        solution = api.solve(problem)
        assert solution.solved, solution.message
        checks = solution.document["bound_check"]
        assert checks["post"]["order"] == 4 and checks["goal"]["order"] == 4
        assert checks["post"]["upper"] <= 0.001 and checks["goal"]["upper"] <= 0.1
        assert not any("moments of q, not the" in w for w in solution.document["warnings"])
        assert_confirmed(problem, solution.controls, samples=100_000)
        plans.append(solution.controls)
    for problem, controls in zip(problems, reversed(plans)):
        system = compile_problem(with_options(problem, SolveOptions(order=4)))
        assert certify(recentred(system, controls), controls).certified


def test_a_plan_the_bound_certifies_is_solved_whatever_ipopt_said():
    """IPOPT's own rows carry a margin below each risk; where it stops short of them (its
    restoration phase, a limit) at a plan the bound certifies, the plan is solved, and the
    message says how IPOPT stopped: never "no plan found that the bound certifies"."""
    import importlib

    from riskplan.compile.centre import recentred
    from riskplan.solve.certify import certify
    from riskplan.solve.ipopt import Attempt
    from riskplan.status import Status

    planner = importlib.import_module("riskplan.solve.planner")
    problem = load_problem(PROBLEMS / "underwater_feasible.yaml")
    solution = api.solve(problem)
    system = compile_problem(problem)
    cert = certify(recentred(system, solution.controls), solution.controls)
    assert cert.certified
    for status in ("Infeasible_Problem_Detected", "Restoration_Failed", "Maximum_Iterations_Exceeded"):
        attempt = Attempt(solution.controls, solution.objective, status, 40, 0.1)
        result = planner._judged(system, "single", attempt, (10, 10), cert, solution.controls, False, {}, {},
                                 lambda _m: None)
        assert result.status is Status.SOLVED
        assert result.message.startswith("solved: every chance constraint is certified") and status in result.message
    short = dataclasses.replace(cert, constraints=[dataclasses.replace(cert.constraints[0], upper=np.ones(
        len(cert.constraints[0].steps)))] + cert.constraints[1:])
    attempt = Attempt(solution.controls, solution.objective, "Infeasible_Problem_Detected", 40, 0.1)
    result = planner._judged(system, "single", attempt, (10, 10), short, solution.controls, False, {}, {},
                             lambda _m: None)
    assert result.status is Status.INFEASIBLE


def test_the_kept_start_is_converged_and_certified_else_certified_else_closest():
    from riskplan.solve.ipopt import Attempt
    from riskplan.solve.multistart import Outcome, choose

    def outcome(index: int, objective: float, status: str, certified: bool, worst: float) -> Outcome:
        cert = SimpleNamespace(certified=certified, constraints=[SimpleNamespace(upper=np.array([worst]), risk=0.1)])
        return Outcome(index, f"start {index}", np.zeros(1), Attempt(np.zeros((1, 1)), objective, status, 1, 0.0),
                       (1, 1), cert)  # type: ignore[arg-type]

    converged = outcome(2, 5.0, "Solve_Succeeded", True, 0.1)
    stopped = outcome(1, 3.0, "Restoration_Failed", True, 0.1)
    close = outcome(0, 1.0, "Solve_Succeeded", False, 0.11)
    assert choose([close, stopped, converged]) is converged
    assert choose([close, stopped]) is stopped
    assert choose([close, outcome(3, 0.5, "Solve_Succeeded", False, 0.2)]) is close
    assert not stopped.summary()["certified"] and converged.summary()["certified"]


@pytest.mark.slow
def test_two_posts_at_risk_1e4_far_out_with_a_heavy_tailed_gust_are_planned_and_confirmed():
    """gusty_posts: where IPOPT's plan misses the posts' risk by its error estimate, a plan is
    still found (on one machine through IPOPT stopping at a certified plan, on another through
    the warm re-solve with the margin widened; which path runs depends on the processor's
    rounding, the verdict must not)."""
    problem = load_problem(ASSETS / "moments" / "gusty_posts.yaml")
    solution = api.solve(problem)
    assert solution.solved, solution.message
    assert all(c["upper"] <= problem_risk for c, problem_risk in
               ((solution.document["bound_check"][o.name], o.risk) for o in problem.obstacles))
    assert_confirmed(problem, solution.controls, samples=100_000)


@pytest.mark.slow
def test_a_certified_plan_where_ipopt_stalled_is_not_traded_for_an_uncertified_one():
    """tiny_pole (risk 1e-5 far out): a start stalls at a certified plan; solved once more from
    it, IPOPT converges to a cheaper plan that misses the pole's risk by its error. The start
    keeps a certified plan (that one solved again with the margin widened, or the stalled one),
    never the uncertified one (the problem was reported infeasible)."""
    problem = load_problem(ASSETS / "moments" / "tiny_pole.yaml")
    solution = api.solve(problem)
    assert solution.solved, solution.message
    assert all(c["upper"] <= c["risk"] for c in solution.document["bound_check"].values())
    assert_confirmed(problem, solution.controls, samples=100_000)
