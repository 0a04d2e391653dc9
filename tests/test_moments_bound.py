"""The moments bound: the best bound on Prob(q <= 0) from E[q^j], j <= 2d, its certificates,
the compiler's E[q^j] rows against Monte Carlo, the automatic order, and plans that it
certifies and Monte Carlo confirms (tests/assets/moments)."""

from __future__ import annotations

import dataclasses
import importlib
import json
import math

import numpy as np
import pytest
from conftest import ASSETS, PROBLEMS, assert_confirmed
from scipy import stats

from riskplan import api
from riskplan.bounds import moments as mb
from riskplan.compile import compile_problem
from riskplan.solve.loworder import MoreMoments
from riskplan.spec import load_problem
from riskplan.status import Status
from riskplan.verify.unimodality import sample_constraints

MOMENTS = ASSETS / "moments"


def _moments(dist, order: int) -> np.ndarray:
    if dist.dist.name == "laplace":  # exact: E[(m + bX)^j] with E[X^k] = k! for even k (scipy integrates)
        m, b = dist.mean(), dist.std() / np.sqrt(2)
        return np.array([sum(math.comb(j, k) * m ** (j - k) * b**k * math.factorial(k) for k in range(0, j + 1, 2))
                         for j in range(order + 1)])
    return np.array([dist.moment(j) for j in range(order + 1)])


def _mixture(order: int) -> np.ndarray:
    return 0.97 * _moments(stats.norm(3, 0.5), order) + 0.03 * _moments(stats.norm(-1, 0.3), order)


@pytest.mark.parametrize("order, expected", [(4, 0.0238), (6, 0.0104), (8, 0.0075)])
def test_the_best_bound_of_a_gaussian_three_sigmas_out(order, expected):
    assert mb.best_bound(_moments(stats.norm(3, 1), order)) == pytest.approx(expected, abs=5e-5)


def test_one_square_is_cantelli_at_order_two_and_weaker_where_the_worst_case_has_mass_below_zero():
    mu, _ = mb.normalized(_moments(stats.norm(3, 1), 2))
    assert mb.one_square_coefficients(mu)[1] == pytest.approx(0.1)
    cases = [(_moments(stats.norm(1.856, 1), 8), 0.133, 0.1127), (_mixture(6), 0.0778, 0.0392)]
    for moments, one_square, best in cases:
        mu, _ = mb.normalized(moments)
        assert mb.one_square_coefficients(mu)[1] == pytest.approx(one_square, abs=5e-4)
        assert mb.best_bound(moments) == pytest.approx(best, abs=5e-4)
        cert = mb.certificate(moments)
        assert cert is not None and cert.kind == "optimal"
        assert cert.value(moments) == pytest.approx(mb.best_bound(moments), rel=1e-8)


def test_one_square_equals_the_best_bound_when_every_other_node_is_positive():
    for moments in (_moments(stats.norm(3, 1), 8), _moments(stats.gamma(4, loc=-0.5), 6),
                    _moments(stats.uniform(-0.2, 3), 4)):
        mu, _ = mb.normalized(moments)
        nodes, _ = mb.canonical_through_zero(mu)
        assert np.all(nodes[np.abs(nodes) > 1e-9] > 0)
        assert mb.one_square_coefficients(mu)[1] == pytest.approx(mb.best_bound(moments), rel=1e-6)


DISTRIBUTIONS = [stats.norm(2, 1), stats.norm(0.5, 1), stats.uniform(-0.3, 2), stats.expon(loc=-0.2),
                 stats.laplace(1.5, 0.6), stats.beta(0.5, 0.5, loc=-0.2, scale=1.5), stats.t(6, loc=2)]


@pytest.mark.parametrize("dist", DISTRIBUTIONS, ids=lambda d: d.dist.name)
@pytest.mark.parametrize("order", [4, 6, 8])
def test_the_bound_holds_and_is_attained_by_the_canonical_representation(dist, order):
    if dist.dist.name == "t" and order > 4:
        pytest.skip("t with 6 degrees of freedom has no moments beyond the fifth")
    moments = _moments(dist, order)
    bound = mb.best_bound(moments)
    assert dist.cdf(0.0) <= bound + 1e-12
    mu, s = mb.normalized(moments)
    nodes, weights = mb.canonical_through_zero(mu)
    np.testing.assert_allclose([np.sum(weights * nodes**j) for j in range(order + 1)], mu, rtol=1e-7, atol=1e-9)
    assert np.any(np.abs(nodes) <= 1e-9) and np.all(weights > 0)
    assert bound == pytest.approx(np.sum(weights[nodes <= 1e-9]))
    cert = mb.certificate(moments)
    grid = np.linspace(-20 * s, 20 * s, 20001)
    g = np.polynomial.polynomial.polyval(grid, cert.g)
    assert np.all(g >= -1e-12) and np.all(g[grid <= 0] >= 1 - 1e-12)
    assert cert.value(moments) == pytest.approx(bound, rel=1e-6, abs=1e-12)


def test_moments_of_no_distribution_certify_nothing():
    impossible = np.array([1.0, 1.0, 0.9, 1.0, 1.0])      # E[q^2] < E[q]^2
    flat = np.array([1.0, 0.0, 1.0, 0.0, 0.5])             # E[q^4] < E[q^2]^2
    for moments in (impossible, flat):
        assert mb.best_bound(moments) == 1.0 and mb.certificate(moments) is None


def test_a_bad_certificate_is_caught_when_rechecked():
    moments = _moments(stats.norm(3, 1), 4)
    cert = mb.certificate(moments)
    entry = {"g": cert.g.tolist(), "moments": moments.tolist(), "moment_error": [0.0] * 5,
             "bound": cert.value(moments) * (1 + 1e-12)}
    assert mb.recheck(entry) is None
    assert "exceeds" in mb.recheck({**entry, "bound": 0.5 * entry["bound"]})
    shifted = np.array(entry["g"])
    shifted[0] -= 0.5
    assert "g is not" in mb.recheck({**entry, "g": shifted.tolist()})
    # the centred form: h is g about c, the moments of q - c those of q
    c = float(moments[1])
    centred_moments = [sum(math.comb(j, i) * (-c) ** (j - i) * moments[i] for i in range(j + 1)) for j in range(5)]
    centred = {"about": c, "h": mb.shifted_coefficients(cert.g, c).tolist(), "moments": centred_moments,
               "moment_error": [1e-12] * 5}
    assert mb.recheck({**entry, "centred": centred}) is None
    assert "h is not" in mb.recheck({**entry, "centred": {**centred, "h": [v * 1.01 for v in centred["h"]]}})
    lowered = [v - 1e-3 * abs(v) for v in centred_moments]
    assert "disagree" in mb.recheck({**entry, "centred": {**centred, "moments": lowered}})


def test_exact_moments_of_q_agree_with_monte_carlo():
    problem = load_problem(MOMENTS / "point_bimodal.yaml")
    system = compile_problem(problem)
    post = next(c for c in system.constraints if c.name == "post")
    assert post.order == 8 and post.powers.shape == (problem.steps, 9, system.size)
    controls = np.column_stack([np.full(problem.steps, 1.4), np.linspace(-0.6, 0.6, problem.steps)])
    from riskplan.compile.centre import recentred

    system = recentred(system, controls)
    post = next(c for c in system.constraints if c.name == "post")
    moments = system.propagate(controls)
    for k in (4, 8, 12):
        exact = post.powers[k - 1] @ moments[k]
        q = sample_constraints(problem, controls, {"post": k}, 400_000, seed=3)["post"]
        for j in range(1, 9):
            sample = q**j
            assert abs(sample.mean() - exact[j]) <= 6 * sample.std() / np.sqrt(len(q)) + 1e-12, (k, j)


def test_auto_takes_the_highest_order_within_the_moment_budget():
    from riskplan.compile.model import MOMENT_BUDGET

    def orders(path):
        system = compile_problem(load_problem(path).with_bound("moments"))
        return system.size, {c.order for c in system.constraints}

    size, chosen = orders(MOMENTS / "point_bimodal.yaml")   # discs: degree 16 moments in (x, y)
    assert chosen == {8} and size <= MOMENT_BUDGET
    size, chosen = orders(PROBLEMS / "underwater_feasible.yaml")   # the degree-5 blob: degree 20 at order 4
    assert chosen == {4, 8} and size <= MOMENT_BUDGET
    size, chosen = orders(PROBLEMS / "ground_vehicle.yaml")   # 155 moments already at two
    assert chosen == {2}


def test_auto_raises_each_constraint_to_the_order_its_moments_already_carry():
    """The blob's E[q^4] needs moments of degree 20; the discs' and the goal's E[q^8] need
    degree 16, already in that basis: they take order 8 at no extra moment, the blob 4."""
    problem = load_problem(PROBLEMS / "underwater_feasible.yaml").with_bound("moments")
    system = compile_problem(problem)
    assert {c.name: c.order for c in system.constraints} == {
        "blob": 4, "disk2": 8, "disk3": 8, "disk4": 8, "goal": 8}
    fixed = compile_problem(problem.with_bound("moments", 4))
    assert {c.order for c in fixed.constraints} == {4}
    assert system.size == fixed.size      # the same moments carried
    blob, goal = system.constraints[0], system.constraints[-1]
    assert blob.powers.shape[1] == 5 and goal.powers.shape[1] == 9


def test_a_bimodal_problem_is_certified_by_moments_where_two_moments_are_not(tmp_path):
    problem = load_problem(MOMENTS / "point_bimodal.yaml")
    solution = api.solve(problem)
    assert solution.solved
    assert {v["order"] for v in solution.document["bound_check"].values()} == {8}
    certificates = solution.document["certificates"]
    assert set(certificates) == {"post", "goal"} and len(certificates["post"]["steps"]) == problem.steps
    for entry in certificates["post"]["steps"].values():
        assert mb.recheck(entry) is None and entry["bound"] <= problem.obstacles[0].risk
    for bound in ("cantelli", "vp"):
        other = api.solve(problem, bound=bound)
        assert not other.solved or other.objective >= solution.objective
    report = api.verify(problem, solution, samples=40_000, seed=7)
    assert report.passed
    assert report.document["certificates"] == {"post": {"checked": 12, "valid": True},
                                               "goal": {"checked": 1, "valid": True}}
    tampered = json.loads(solution.to_json())
    tampered["certificates"]["post"]["steps"]["3"]["bound"] *= 0.5
    assert not api.verify(problem, tampered, samples=2_000, seed=7).passed


def test_moments_cost_less_than_cantelli_on_a_shipped_problem():
    problem = load_problem(PROBLEMS / "underwater_feasible.yaml")
    problem = dataclasses.replace(problem, obstacles=[dataclasses.replace(o, risk=0.05) for o in problem.obstacles])
    moments = api.solve(problem, bound="moments")
    cantelli = api.solve(problem, bound="cantelli")
    assert moments.solved and cantelli.solved
    assert moments.objective < cantelli.objective
    assert api.verify(problem, moments, samples=20_000, seed=2).passed


def test_the_cli_takes_an_order_and_refuses_it_without_the_moments_bound(cli, tmp_path):
    out = tmp_path / "plan.json"
    result = cli("solve", MOMENTS / "point_bimodal.yaml", "-o", out, "--order", "4")
    assert result.code == 0
    assert {v["order"] for v in json.loads(out.read_text())["bound_check"].values()} == {4}
    result = cli("solve", PROBLEMS / "underwater_feasible.yaml", "-o", out, "--order", "4")
    assert result.code == 2 and "--order" in result.stderr and "moments" in result.stderr
    result = cli("solve", MOMENTS / "point_bimodal.yaml", "-o", out, "--min-risk")
    assert result.code == 2 and "min-risk" in result.stderr


def test_a_problem_changed_in_python_is_not_served_from_the_cache_of_its_file(tmp_path, monkeypatch):
    monkeypatch.setenv("RISKPLAN_CACHE_DIR", str(tmp_path))
    problem = load_problem(PROBLEMS / "underwater_feasible.yaml")
    tighter = dataclasses.replace(problem, obstacles=[dataclasses.replace(o, risk=0.01) for o in problem.obstacles])
    assert api.solve(problem).solved
    again = api.solve(tighter)
    assert again.document["compile_cache"] == "miss"
    assert not again.solved and "needed <= 0.01" in again.message     # VP cannot certify 0.01 there


CANCELLING = """
name: angle-powers
horizon: {steps: 1, dt: 0.2}
states: [x, y, h]
controls: {u: {}}
noise:
  w1: {dist: uniform, low: 0.0, high: 0.25}
  w2: {dist: uniform, low: 0.0, high: 0.25}
dynamics:
  x: dt*u + dt*cos(h + w2)
  y: dt*u*w1 + dt*sin(2*h)
  h: h + dt*(u + w1)
initial:
  x: {dist: uniform, low: 0.0, high: 0.25}
  y: {dist: uniform, low: 0.0, high: 0.25}
  h: {dist: uniform, low: 0.0, high: 0.25}
parameters:
  r: {dist: uniform, low: 0.0, high: 0.25}
risk: 0.1
bound: moments
order: 8
obstacles:
  - {name: o, p: (x - 1)**2 + (y + r)**2 - 0.25}
"""


def test_the_error_estimate_covers_the_cancellation_of_high_trigonometric_powers(monkeypatch):
    """sin^2 = 1 - cos^2 at high powers cancels in the transition's coefficients: E[cos(h)^19]
    one step on comes out 0.7793 against 0.7829. Such orders are refused; and where they are
    let through, the certification's error estimate covers the error."""
    from scipy import integrate

    from riskplan.compile import system as compiler
    from riskplan.compile.centre import recentred
    from riskplan.solve.certify import propagate_with_error
    from riskplan.spec import problem_from_text

    problem = problem_from_text(CANCELLING)
    with pytest.raises(Exception, match="power"):
        compile_problem(problem)
    monkeypatch.setattr(compiler, "MAX_TRIG_POWER", 99)
    system = recentred(compile_problem(problem), np.zeros((1, 1)))
    column = system.aug_vars.index("cos(h)")
    power = max(m[column] for m in system.basis)
    assert power > 10
    i = system.basis.index(tuple(power if j == column else 0 for j in range(len(system.aug_vars))))
    m, error = propagate_with_error(system, np.zeros((1, 1)))
    true = integrate.dblquad(lambda b, a: np.cos(a + 0.2 * b) ** power, 0, 0.25, 0, 0.25)[0] / 0.0625
    assert abs(m[1, i] - true) > 1e-4                   # the cancellation is real ...
    assert abs(m[1, i] - true) <= error[1, i]           # ... and the estimate covers it


def test_min_risk_with_more_moments_is_refused_before_the_solve(cli, tmp_path, monkeypatch):
    """--min-risk searches the two-moment bounds: with the default moments bound at order 4
    (a point in 3D) it is exit 2 with the way out, and no solve is started."""
    from riskplan import pipeline

    def no_solve(*args, **kwargs):
        raise AssertionError("solved before refusing")

    monkeypatch.setattr(pipeline, "_solved", no_solve)
    out = tmp_path / "plan.json"
    result = cli("solve", ASSETS / "homotopy" / "point3d_ball.yaml", "--min-risk", "-o", out)
    assert result.code == 2
    message = " ".join(result.stderr.split())
    assert "--min-risk searches the two-moment bounds" in message and "--bound cantelli" in message
    assert not out.exists()


@pytest.mark.slow
def test_a_tiny_risk_far_from_the_origin_is_certified_and_confirmed():
    """A post on the straight path 3 km out, Laplace and U-shaped noise, risk 0.001, the
    default bound (order 8): the certificate of the NLP's coordinates misses the risk by 1e-7
    (the order-8 g amplifies the moments' errors); about the plan's own twin it holds."""
    problem = load_problem(MOMENTS / "tiny_risk_far.yaml")
    solution = api.solve(problem)
    assert solution.solved, solution.message
    assert {v["order"] for v in solution.document["bound_check"].values()} == {8}
    assert solution.document["bound_check"]["post"]["upper"] <= 0.001
    assert api.verify(problem, solution, samples=200_000, seed=5).passed


@pytest.mark.slow
def test_more_moments_never_cost_more_where_a_start_fails(monkeypatch):
    """A moving obstacle in a map frame, a U-shaped initial spread: at order 6 the start on
    the cheaper side needs 160 iterations, so with a share of 100 it runs out. The best
    bound from six moments is never above the one from four, so the order-6 plan must cost
    no more than the order-4 plan: the order-4 plan, one more start, finds that side, with
    a start's share of the iterations (not the whole limit of a single start; less, since
    a usual start is certified). Monte Carlo confirms the plan."""
    from riskplan.solve.loworder import BESIDE_CERTIFIED

    problem = load_problem(MOMENTS / "moving_bimodal.yaml")
    four = api.solve(problem, bound="moments", order=4)
    monkeypatch.setattr(importlib.import_module("riskplan.solve.planner"), "START_ITERATIONS", 100)
    planner = importlib.import_module("riskplan.solve")
    limits, solve = {}, planner.solve

    def recorded(*args, **kwargs):
        limits[kwargs.get("label")] = kwargs.get("max_iter")
        return solve(*args, **kwargs)

    monkeypatch.setattr(planner, "solve", recorded)
    six = api.solve(problem, bound="moments", order=6)
    assert four.solved and six.solved, (four.message, six.message)
    usual = six.starts[:-1]
    assert not all(s["certified"] for s in usual)
    assert limits["order-4 plan"] == (BESIDE_CERTIFIED if any(s["certified"] for s in usual) else 100)
    assert six.objective <= four.objective * (1 + 1e-6)
    assert [s["label"] for s in six.starts][-1] == "order-4 plan"
    assert six.document["low_order"]["objective"] == pytest.approx(four.objective, rel=1e-6)
    assert api.verify(problem, six, samples=50_000, seed=3).passed


def test_the_lower_plan_has_four_moments_or_two_where_none_is_above_four():
    """One more start where a start fails: from order 8 (discs in the plane) the plan at
    order 4; from order 4 (a double integrator's default) the plan with two moments."""
    from riskplan.solve.loworder import lowered

    post = ASSETS / "homotopy" / "integrator_post.yaml"
    for path, full, cap in ((MOMENTS / "point_bimodal.yaml", 8, 4), (post, 4, 2)):
        problem = load_problem(path)
        system = compile_problem(problem)
        assert {c.order for c in system.constraints} == {full}
        lower = lowered(problem, system)
        assert lower is not None and lower[1] == cap
        assert {c.order for c in compile_problem(lower[0]).constraints} == {cap}
    cantelli = load_problem(post).with_bound("cantelli")
    assert lowered(cantelli, compile_problem(cantelli)) is None


def test_where_four_moments_are_over_their_budget_a_failed_solve_says_which_order_to_ask_for(monkeypatch):
    """scaled_thrust: noise scales the accelerations (no fixed spread), so the general budget
    gives its post two moments of q and no plan is certified at risk 0.02. With four over
    their budget (here cut to 100 moments) the message names the order to ask for; a file
    that asked for its bound gets no such hint and no second solve."""
    from riskplan.solve import loworder

    monkeypatch.setattr(loworder, "MORE_MOMENTS_BUDGET", 100)
    solution = api.solve(load_problem(MOMENTS / "scaled_thrust.yaml"))
    assert solution.status == "infeasible"
    message = " ".join(solution.message.split())
    assert "order auto took 2 moments of q" in message and "--order 4" in message
    more = solution.document["more_moments"]
    assert more["order"] == 4 and more["moments"] is None and more["status"] is None and not more["used"]
    cantelli = api.solve(load_problem(MOMENTS / "scaled_thrust.yaml"), bound="cantelli")
    assert cantelli.status == "infeasible" and "--order" not in cantelli.message
    assert cantelli.document.get("more_moments") is None


def test_a_failed_solve_with_four_moments_too_says_so():
    more = MoreMoments(4, 283, Status.INFEASIBLE, 38.7, 6.5)
    assert more.note() == ("; order auto took two moments of q (its moment budget), and with 4 (283 moments) "
                           "no plan is certified either (infeasible)")
    assert more.to_json() == {"order": 4, "took": 2, "moments": 283, "status": "infeasible", "objective": 38.7,
                              "seconds": 6.5, "used": False}
    six = MoreMoments(6, 377, Status.SOLVER_FAILED, None, 4.0, took=4)
    assert six.note() == ("; order auto took 4 moments of q (its moment budget), and with 6 (377 moments) "
                          "no plan is certified either (solver_failed)")


@pytest.mark.slow
@pytest.mark.parametrize("name, took, order, moments", [("scaled_thrust", 2, 4, 415), ("drone_balloon", 4, 6, 377)])
def test_where_the_orders_auto_took_certify_no_plan_it_solves_with_the_next_and_monte_carlo_confirms(
        name, took, order, moments):
    """scaled_thrust under order auto: two moments of q certify no plan at risk 0.02, so the
    problem is solved once more with four (415 moments, within the 500 of that budget).
    drone_balloon (a bimodal balloon on the straight path, mission risk 0.001, goal 0.01):
    four moments (129), which certify no plan (IPOPT ends at a plan 3x the cost, the goal's
    bound 0.018), then six (377). Each: the plan the file with that order gets, certified
    and confirmed (the mission risk too)."""
    problem = load_problem(MOMENTS / f"{name}.yaml")
    solution = api.solve(problem)
    assert solution.solved, solution.message
    more = solution.document["more_moments"]
    assert more["used"] and more["status"] == "solved"
    assert (more["took"], more["order"], more["moments"]) == (took, order, moments)
    asked = api.solve(problem.with_bound("moments", order))
    assert solution.objective == pytest.approx(asked.objective, rel=1e-6)
    assert_confirmed(problem, solution.controls)


@pytest.mark.slow
def test_a_tiny_risk_far_out_at_order_8_is_planned_and_confirmed():
    """point_far_tiny (10 km out, risk 0.001, order 8, 40 steps): every usual start fails
    within its share, on the coarse horizon too; there the order-4 plan's start is certified,
    and the fine solve from the coarse plan is too (21 s; 42 s while the coarse problem had
    no order-4 start, was not solved and the fine one ran its four usual starts)."""
    problem = load_problem(ASSETS / "long" / "point_far_tiny.yaml")
    solution = api.solve(problem)
    assert solution.solved, solution.message
    assert solution.document["coarse"]["used"]
    assert_confirmed(problem, solution.controls)


def test_where_no_start_converges_at_the_full_orders_the_lower_plan_is_kept_if_they_certify_it(monkeypatch):
    """The best bound from four moments is never above two moments' (Cantelli), so the
    two-moment plan is feasible at order 4; where IPOPT converges there from no start (here
    cut to two iterations at order 4), that plan is kept if order 4 certifies it as it is,
    and Monte Carlo confirms it. Where the full orders do not certify it, the solve still
    fails."""
    problem = load_problem(ASSETS / "homotopy" / "integrator_post.yaml")
    planner = importlib.import_module("riskplan.solve")
    solve = planner.solve

    def cut(system, *args, **kwargs):
        if max(c.order for c in system.constraints) > 2:
            kwargs["max_iter"] = 2
        return solve(system, *args, **kwargs)

    monkeypatch.setattr(planner, "solve", cut)
    kept = api.solve(problem, cache=False)
    low = kept.document["low_order"]
    assert kept.solved, kept.message
    assert low["order"] == 2 and low["used"] and low["as_is"]
    assert not any(s["certified"] for s in kept.starts)
    assert kept.objective == pytest.approx(low["objective"], rel=1e-12)
    assert {v["order"] for v in kept.document["bound_check"].values()} == {4}
    assert "as it is" in kept.message and "from no start" in kept.message
    assert api.verify(problem, kept, samples=20_000, seed=5).passed

    certification = importlib.import_module("riskplan.solve.certify")
    certify = certification.certify
    monkeypatch.setattr(certification, "certify", lambda system, controls: _uncertified(certify(system, controls)))
    failed = api.solve(problem, cache=False)
    assert not failed.solved and not failed.document["low_order"]["as_is"]


def _uncertified(cert):
    """A certification that certifies nothing: every bound's upper value at 1."""
    for c in cert.constraints:
        c.upper = np.ones_like(np.asarray(c.upper, dtype=float))
    return cert


def test_the_full_orders_never_keep_a_costlier_plan_than_the_lower_plan_they_certify(monkeypatch):
    """Where the plan certified at the full orders costs more than the lower plan (here the
    order-4 results' objectives are inflated, and one of them fails, so that the lower plan
    is tried), the lower plan is kept, certified at the full orders as it is."""
    problem = load_problem(ASSETS / "homotopy" / "integrator_post.yaml")
    planner = importlib.import_module("riskplan.solve")
    solve = planner.solve

    def costlier(system, *args, **kwargs):
        result = solve(system, *args, **kwargs)
        if max(c.order for c in system.constraints) > 2:
            result.objective *= 1.5
            result.starts[0]["certified"] = False  # a start failed: the lower plan is one more
        return result

    monkeypatch.setattr(planner, "solve", costlier)
    kept = api.solve(problem, cache=False)
    low = kept.document["low_order"]
    assert kept.solved and low["as_is"] and "costs less" in kept.message
    assert kept.objective == pytest.approx(low["objective"], rel=1e-12)
    assert {v["order"] for v in kept.document["bound_check"].values()} == {4}


def test_the_solve_time_counts_the_usual_starts_and_the_lower_orders_start():
    """The plan from the lower orders kept or not, the solve's seconds are those of both runs
    (a 40-step unicycle's table said "solve 4.87" of a 40.7 s run whose usual starts took 37 s)."""
    from types import SimpleNamespace

    from riskplan.solve.loworder import LowOrderStart
    from riskplan.status import Status

    def result(status, objective, solve, starts):
        return SimpleNamespace(status=status, objective=objective, start=0, starts=starts,
                               timings={"nlp_build": 0.5, "solve": solve})

    for again_objective in (10.0, 30.0):   # kept from the lower orders' start, then not
        low = LowOrderStart(order=2, status=Status.SOLVED, objective=9.0, seconds=1.0, controls=np.zeros((3, 1)))
        usual = result(Status.SOLVED, 20.0, 37.0, [{"index": 0}, {"index": 1}])
        again = result(Status.SOLVED, again_objective, 5.0, [{"index": 0}])
        kept = low.combined(usual, again)
        assert kept.timings["solve"] == pytest.approx(42.0) and kept.timings["nlp_build"] == pytest.approx(1.0)
        assert len(kept.starts) == 3



def test_a_goal_smaller_than_the_spread_says_that_its_mean_is_on_the_wrong_side():
    """A 1D goal of half-width 0.05 around a state spread 0.3: E[q] < 0 at every plan, the
    moments bound is 1 there, and the message says why (not only "best bound 1")."""
    text = ("name: wide\nhorizon: {steps: 4, dt: 0.5}\nstates: [x]\ncontrols: {u: {low: -2, high: 2}}\n"
            "noise: {w: {dist: normal, mean: 0, std: 0.15}}\ndynamics: {x: x + dt*u + w}\n"
            "initial: {x: {dist: normal, mean: 0, std: 0.1}}\nbound: moments\norder: 4\nrisk: 0.1\n"
            "obstacles:\n  - {name: wall, p: x + 5}\ngoal: {p: (x - 1)**2 - 0.05**2, risk: 0.1}\n")
    solution = api.solve(api.parse_problem(text))
    assert solution.status == "infeasible"
    assert "E[q] <= 0" in solution.message and "wrong side" in solution.message
