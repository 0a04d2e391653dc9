"""The full certificate of the moments bound: its sums of squares (riskplan.bounds.squares),
its NLP rows (riskplan.nlp.extras), and the solve that uses it where the one-square
certificate falls short of the best bound (riskplan.solve.refine)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import ASSETS
from numpy.polynomial import polynomial as P
from scipy import stats

from riskplan import api, bounds
from riskplan.bounds import moments as mb
from riskplan.bounds.squares import half_line_squares, square_sum, two_squares
from riskplan.compile import compile_problem
from riskplan.nlp.extras import full_layout, paired
from riskplan.nlp.transcription import build
from riskplan.solve.certify import certify
from riskplan.solve.planner import solve
from riskplan.spec import load_problem

MOMENTS = ASSETS / "moments"


def _moments(dist, order: int) -> np.ndarray:
    return np.array([dist.moment(j) for j in range(order + 1)])


def _mixture(order: int) -> np.ndarray:
    return 0.97 * _moments(stats.norm(3, 0.5), order) + 0.03 * _moments(stats.norm(-1, 0.3), order)


CASES = [_moments(stats.norm(1.856, 1), 8), _mixture(6), _moments(stats.gamma(4, loc=-0.5), 6),
         _moments(stats.uniform(-0.2, 3), 4), _moments(stats.norm(3, 1), 8)]


@pytest.mark.parametrize("moments", CASES)
def test_every_best_certificate_is_two_squares_and_one_plus_a_half_line_sum(moments):
    mu, _ = mb.normalized(moments)
    g = mb.valid(mb.optimal_g(mb.canonical_through_zero(mu)[0], 1.0))
    assert g is not None
    scale = np.max(np.abs(g))
    A, B = paired(*two_squares(g))
    assert B[-1] == 0.0 and len(A) == len(g) // 2 + 1
    assert np.max(np.abs(square_sum(A, B) - g)) <= 1e-5 * scale
    C, D, E, F = half_line_squares(P.polysub(g, [1.0]))
    rebuilt = P.polyadd(P.polyadd(square_sum(C, D), P.polymul([0.0, -1.0], square_sum(E, F))), [1.0])
    assert np.max(np.abs(rebuilt - g)) <= 1e-4 * scale
    assert len(C) == len(A) and len(E) == len(A) - 1


def test_the_rows_at_the_start_are_the_best_certificate_and_its_coefficient_matching():
    problem = load_problem(MOMENTS / "point_bimodal.yaml")
    system = compile_problem(problem)
    goal = len(system.constraints) - 1
    guess = system.guess_controls()
    program = build(system, "single", guess, full=frozenset({goal}))
    one_square = build(system, "single", guess)
    # d = 4: A, C of 5 coefficients, B, D, E of 4, F of 3
    assert program.size[0] == one_square.size[0] - 4 + sum(b - a for a, b in full_layout(4))
    g = np.asarray(ca.Function("g", [program.x], [program.g])(program.x0)).ravel()
    n_equal = program.n_dynamics
    assert n_equal == 9 and np.max(np.abs(g[:n_equal])) <= 1e-4
    c = certify(system, guess).constraints[goal]
    best = c.values[0]
    one_square = mb.one_square_coefficients(mb.normalized(c.certificates[0].moments)[0])[1]
    assert one_square > best + 1e-3       # the start is one where the two differ
    target = bounds.target_risk(problem.goal.risk, program.constraint_tolerance, 1.0)
    assert g[-1] == pytest.approx(target - best, abs=1e-4)    # the goal's row comes last


def test_the_full_certificate_buys_cost_where_the_one_square_falls_short():
    """point_bimodal's goal: the one-square certificate is binding at 0.1 where the best bound
    at the same plan is lower; solved again with the full certificate the plan is cheaper,
    certified, and Monte Carlo confirms it. The same problem 2 km away gives the same plan."""
    solution = api.solve(load_problem(MOMENTS / "point_bimodal.yaml"))
    full = solution.document["full_certificate"]
    assert solution.solved and full["used"] and full["constraints"] == ["goal"]
    assert solution.objective == full["objective"] < full["objective_before"] * 0.99
    assert solution.document["bound_check"]["goal"]["upper"] <= 0.1
    report = api.verify(load_problem(MOMENTS / "point_bimodal.yaml"), solution, samples=40_000, seed=11)
    assert report.passed
    far = api.solve(load_problem(MOMENTS / "shifted_bimodal.yaml"))
    assert far.solved and far.document["full_certificate"]["used"]
    assert far.objective == pytest.approx(solution.objective, rel=1e-6)


def test_no_full_certificate_where_the_one_square_one_is_the_best():
    """Two moments (Cantelli) and a plan whose one-square rows are the best bound: nothing to refine."""
    problem = load_problem(MOMENTS / "point_bimodal.yaml").with_bound("cantelli")
    result = solve(compile_problem(problem))
    assert result.full_certificate is None


@pytest.mark.parametrize("over_as_computed, solves", [(True, 1), (False, 2)])
def test_the_refined_plan_is_solved_again_only_where_its_errors_put_it_over(monkeypatch, over_as_computed, solves):
    """A refined plan that converged but is not certified is solved once more with a margin
    that covers its errors only where every bound as computed is within its risk; where a bound
    is over as computed (aerial at order 8: its goal bounded with six moments only at the refined
    plan, 0.122) a wider margin cannot help, and the second solve is not made."""
    import dataclasses

    from riskplan.solve import refine as refine_module
    from riskplan.solve.ipopt import Attempt

    problem = load_problem(MOMENTS / "point_bimodal.yaml")
    solution = api.solve(problem)
    system = compile_problem(problem)
    controls = solution.controls
    cert = certify(system, controls)
    goal = len(cert.constraints) - 1
    assert refine_module.short_constraints(cert) == frozenset({goal})
    c = cert.constraints[goal]
    over = dataclasses.replace(c, values=np.where(c.values == c.values.max(), 1.5 * c.risk if over_as_computed
                                                  else 0.99 * c.risk, c.values),
                               upper=np.full_like(c.upper, 1.2 * c.risk))
    refused = dataclasses.replace(cert, constraints=[*cert.constraints[:goal], over])
    assert not refused.certified
    calls = []

    def solved(system, transcription, controls, selected, verbose, max_iter, timings, widen=1.0):
        calls.append(widen)
        return Attempt(controls, 1.0, "Solve_Succeeded", 5, 0.1), (1, 1), refused

    monkeypatch.setattr(refine_module, "_solved", solved)
    attempt = Attempt(controls, float(solution.objective) + 1.0, "Solve_Succeeded", 5, 0.1)
    _, _, _, summary = refine_module.refine(attempt, cert, "single", False, 100, {"nlp_build": 0.0, "solve": 0.0},
                                            lambda _msg: None)
    assert len(calls) == solves and not summary.used
