"""Single and multiple shooting through the means (riskplan.nlp.means): which systems
qualify, that their moments are the propagated ones, and that the plan is single shooting's."""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest
from conftest import ASSETS, PROBLEMS, assert_confirmed

from riskplan import api
from riskplan.compile import compile_problem
from riskplan.compile.model import FIXED_SPREAD_BUDGET, MOMENT_BUDGET
from riskplan.nlp.means import MeanShooting
from riskplan.nlp.steps import step_functions
from riskplan.nlp.transcription import MEAN_VARIABLES, MEANS, auto_transcription, build
from riskplan.solve import solve
from riskplan.spec import load_problem, problem_from_text

CORRIDOR = ASSETS / "moments" / "corridor_far.yaml"
POST = ASSETS / "homotopy" / "integrator_post.yaml"

BASE = """
name: spread
horizon: {{steps: 4, dt: 0.1}}
states: [x, y]
controls:
  v: {{low: 0, high: 2}}
  a: {{}}
noise:
  w: {{dist: uniform, low: -0.1, high: 0.1}}
dynamics:
  x: {x}
  y: {y}
initial:
  x: {{dist: normal, mean: 0, std: 0.01}}
  y: {{dist: normal, mean: 0, std: 0.01}}
goal: {{p: (x - 1)**2 + y**2 - 0.5**2, risk: 0.2}}
cost: {{stage: v**2 + a**2}}
"""


@pytest.mark.parametrize("x, y, fixed", [
    ("x + dt*y + dt*v", "y + dt*(a + w)", True),                  # a double integrator
    ("x + dt*(1 + t)*y + dt*cos(v)", "0.9*y + dt*(a**2 + w**3)", True),   # time-varying, nonlinear in u and w
    ("x + dt*cos(y)*v", "y + dt*(a + w)", False),                 # a heading: cos of a state
    ("x + dt*v*(1 + w)", "y + dt*a", False),                      # a speed multiplies a noise
    ("x*(1 + dt*w) + dt*v", "y + dt*a", False),                   # a noise multiplies a state
    ("x + dt*v*y", "y + dt*a", False),                            # a control multiplies a state
])
def test_the_controls_move_only_the_means_exactly_where_the_dynamics_say_so(x, y, fixed):
    # two moments of q: the closure the decision is made on, without order 8's moments
    system = compile_problem(problem_from_text(BASE.format(x=x, y=y)).with_bound("cantelli"))
    assert system.fixed_spread is fixed


def _controls(system, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    low = np.array([-2.0 if c["low"] is None else c["low"] for c in system.controls])
    high = np.array([2.0 if c["high"] is None else c["high"] for c in system.controls])
    return low + (high - low) * rng.random((system.steps, len(system.controls)))


@pytest.mark.parametrize("path, order", [(CORRIDOR, 4), (POST, 4)])
def test_the_moments_through_the_means_are_the_propagated_moments(path, order):
    """At controls far from the guess the moments S(mu_k - r_k) C_k, with C_k taken once at
    the guess, equal the moments propagated step by step (corridor_far at order 4: 415
    moments of degree up to 8, 3 km from the origin)."""
    problem = load_problem(path)
    system = compile_problem(problem.with_bound("moments", order) if order else problem)
    assert system.fixed_spread
    guess = system.guess_controls()
    T, nu = guess.shape
    Uflat = ca.MX.sym("u", T * nu)
    layout = MEANS.layout(system, step_functions(system), guess, system.propagate(guess), Uflat,
                          ca.reshape(Uflat, nu, T))
    moments = ca.Function("m", [Uflat], [ca.horzcat(*layout.moments)])
    for seed in range(2):
        controls = _controls(system, seed)
        expected = system.propagate(controls)
        got = np.array(moments(controls.ravel())).T
        size = np.max(np.abs(expected), axis=0)
        assert np.max(np.abs(got - expected) / size) < 1e-9


def test_above_the_budget_single_shooting_runs_through_the_means():
    corridor = compile_problem(load_problem(CORRIDOR).with_bound("moments", 4))
    assert corridor.size > MOMENT_BUDGET and MEANS.applies(corridor)
    assert not MEANS.applies(compile_problem(load_problem(POST).with_bound("cantelli")))     # 54 moments
    assert not MEANS.applies(compile_problem(load_problem(ASSETS / "homotopy" / "unicycle_ellipse.yaml")))


def test_the_plan_through_the_means_is_single_shootings(monkeypatch):
    """The same NLP: integrator_post under Cantelli's bound (54 moments) solved through the
    means (forced below the budget) reaches single shooting's plan from both sides."""
    problem = load_problem(POST).with_bound("cantelli")      # 54 moments: below the budget
    usual = solve(compile_problem(problem), "single", jobs=1)
    monkeypatch.setattr(MeanShooting, "applies", staticmethod(lambda s: s.fixed_spread))
    means = solve(compile_problem(problem), "single", jobs=1)
    assert usual.status == means.status == "solved"
    assert means.objective == pytest.approx(usual.objective, rel=1e-6)
    assert [s["certified"] for s in means.starts] == [s["certified"] for s in usual.starts]


@pytest.mark.slow
def test_a_double_integrator_gets_four_moments_and_is_confirmed():
    """corridor_far under the default bound: order 4 (415 moments, within the budget of a
    system whose controls move only the means), solved through the means, less than half
    the cost of Cantelli's plan (its two moments), and Monte Carlo confirms it."""
    problem = load_problem(CORRIDOR)
    system = compile_problem(problem)
    assert {c.order for c in system.constraints} == {4} and system.size <= FIXED_SPREAD_BUDGET
    assert MEANS.applies(system)
    plan = solve(system)
    cantelli = solve(compile_problem(problem.with_bound("cantelli")))
    assert plan.status == cantelli.status == "solved"
    assert plan.objective < 0.5 * cantelli.objective
    assert_confirmed(problem, plan.controls)


def test_auto_counts_the_moments_the_rows_read_where_the_controls_move_only_the_means():
    """Where the controls move only the means, auto's closure may hold up to
    FIXED_SPREAD_BUDGET moments if the chance rows read at most MOMENT_BUDGET: a double
    integrator in the plane gets order 4 (415 moments, its rows read 41), a point in 3D stays
    at 4 (order 6 would read 377); a unicycle keeps the general budget."""
    homotopy = ASSETS / "homotopy"
    for path, order, fixed in ((CORRIDOR, 4, True), (POST, 4, True), (homotopy / "point3d_ball.yaml", 4, True),
                               (homotopy / "unicycle_ellipse.yaml", 2, False)):
        system = compile_problem(load_problem(path))
        assert system.fixed_spread is fixed
        assert {c.order for c in system.constraints} == {order}, path.name
        assert system.size <= (FIXED_SPREAD_BUDGET if fixed else MOMENT_BUDGET)


@pytest.mark.slow
def test_a_long_double_integrator_is_solved_through_the_means_and_confirmed():
    """corridor_far over 40 steps of 0.15 (from its 10-step plan): through the means the
    exact Hessian does not nest T deep, and IPOPT continues with it past single shooting's
    32 steps (with L-BFGS alone the 60-step version ran 1000 iterations, exit 4)."""
    text = CORRIDOR.read_text().replace("horizon: {steps: 15, dt: 0.4}", "horizon: {steps: 40, dt: 0.15}")
    problem = problem_from_text(text)
    assert MEANS.applies(compile_problem(problem)) and MEANS.continues_with_exact_hessian(40)
    plan = api.solve(problem)
    assert plan.solved
    assert_confirmed(problem, plan.controls)


def test_the_solve_table_names_the_order_auto_took(cli, tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(BASE.format(x="x + dt*v", y="y + dt*(a + w)"))
    result = cli("solve", path, "-o", tmp_path / "p.json")
    assert result.code == 0
    goal = json.loads((tmp_path / "p.json").read_text())["bound_check"]["goal"]
    # and how many of them the binding step's certificate used, where fewer (their errors)
    used = "" if goal["moments_used"] == 8 else f", {goal['moments_used']} used at k={goal['step']}"
    assert f"goal miss bound (moments, order 8{used})" in result.stdout


@pytest.mark.parametrize("path, order", [(CORRIDOR, 4), (POST, 2)])
def test_multiple_shooting_in_the_means_starts_on_the_dynamics_with_the_propagated_moments(path, order):
    """At the start made from controls far from the guess the means' defects vanish and the
    moments read from the means are the propagated ones (corridor_far 3 km out at order 4)."""
    problem = load_problem(path)
    system = compile_problem(problem.with_bound("moments", order) if order > 2 else problem.with_bound("cantelli"))
    guess = system.guess_controls()
    program = build(system, "multiple", guess)
    assert program.method is MEAN_VARIABLES and program.transcription == "multiple"
    T, nu, d = system.steps, len(system.controls), len(system.states)
    # the means beside the controls and the certificates' variables (as in single shooting)
    assert program.size[0] == T * d + build(system, "single", guess).size[0]
    Uflat = ca.MX.sym("u", T * nu)
    layout = MEAN_VARIABLES.layout(system, step_functions(system), guess, system.propagate(guess), Uflat,
                                   ca.reshape(Uflat, nu, T))
    moments = ca.Function("m", [layout.x], [ca.horzcat(*layout.moments)])
    defects = ca.Function("d", [layout.x], layout.g_dyn)
    for seed in range(2):
        controls = _controls(system, seed)
        x = program.start(system, controls)[: layout.x.numel()]
        assert np.max(np.abs(np.array(defects(x)))) < 1e-9
        expected = system.propagate(controls)
        got = np.array(moments(x)).T
        assert np.max(np.abs(got - expected) / np.max(np.abs(expected), axis=0)) < 1e-9


def test_auto_takes_multiple_shooting_in_the_means_and_single_shooting_elsewhere():
    homotopy = ASSETS / "homotopy"
    for path in (CORRIDOR, POST, homotopy / "point3d_ball.yaml", ASSETS / "moments" / "point_bimodal.yaml"):
        system = compile_problem(load_problem(path))
        assert system.in_means and auto_transcription(system) == "multiple", path.name
    for path in (homotopy / "unicycle_ellipse.yaml", PROBLEMS / "underwater_feasible.yaml"):
        system = compile_problem(load_problem(path))
        assert not system.in_means and auto_transcription(system) == "single", path.name


@pytest.mark.parametrize("name", ["point3d_ball", "integrator_gap"])
def test_multiple_shooting_in_the_means_reaches_single_shootings_plan_from_every_start(name):
    """point3d_ball diverged in multiple shooting of its 129 moments (a constraint violation
    of 2.6e9 after 150 restoration iterations); integrator_gap's start from its twin's plan
    ran 1000 iterations with the means in units of their standard deviation."""
    system = compile_problem(load_problem(ASSETS / "homotopy" / f"{name}.yaml"))
    single = solve(system, "single", jobs=1)
    multiple = solve(system, "multiple", jobs=1)
    assert single.status == multiple.status == "solved"
    assert multiple.objective == pytest.approx(single.objective, rel=1e-6)
    assert multiple.starts[0]["certified"]
    assert_confirmed(load_problem(ASSETS / "homotopy" / f"{name}.yaml"), multiple.controls)
