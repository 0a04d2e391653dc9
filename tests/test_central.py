"""Multiple shooting in central moments (riskplan.nlp.central): its start obeys the dynamics,
its chance rows are the usual multiple-shooting rows, and it finds the plan round a post
where the moments about the start fail."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import PROBLEMS, ROOT, assert_confirmed

from riskplan.compile import compile_problem
from riskplan.nlp.central import VARIABLES
from riskplan.nlp.rotation import rotation_of
from riskplan.nlp.shooting import TRANSCRIPTIONS
from riskplan.nlp.transcription import build
from riskplan.solve import solve
from riskplan.solve.search import initial_guess
from riskplan.spec import load_problem, problem_from_text

POST = ROOT / "tests" / "assets" / "homotopy" / "integrator_post.yaml"
HOMOTOPY, LONG = ROOT / "tests" / "assets" / "homotopy", ROOT / "tests" / "assets" / "long"


def _controls(system, seed: int) -> np.ndarray:
    """Controls drawn inside their bounds (or within 1 of 0 where unbounded)."""
    rng = np.random.default_rng(seed)
    low = np.array([-1.0 if c["low"] is None else max(c["low"], -1.0) for c in system.controls])
    high = np.array([1.0 if c["high"] is None else min(c["high"], 1.0) for c in system.controls])
    return low + (high - low) * rng.random((system.steps, len(system.controls)))


@pytest.mark.parametrize("path", [POST, PROBLEMS / "aerial.yaml", PROBLEMS / "underwater_feasible.yaml",
                                  LONG / "integrator_far.yaml", HOMOTOPY / "unicycle_ellipse.yaml",
                                  LONG / "unicycle_long.yaml"])
def test_the_central_start_obeys_the_dynamics_and_gives_the_rows_of_multiple_shooting(path, monkeypatch):
    """At the start made from any controls the defects vanish, and every chance row equals
    multiple shooting's (about the start) at the same controls: E[q] and E[q^2] do not depend
    on the point the moments are taken about, nor on the frame an angle's sin and cos are
    taken in. The means here travel 0.5-2 m, integrator_far's sit 3 km from the origin, and
    the unicycles turn."""
    system = compile_problem(_two_moments(load_problem(path)) if path == POST else load_problem(path))
    assert TRANSCRIPTIONS["multiple"].fallback(system) == "central"
    guess = initial_guess(system)
    # the same rows of the same E[q] and E[q^2] (central moments write them in another form)
    monkeypatch.setattr(VARIABLES["central"], "row_form", TRANSCRIPTIONS["multiple"].row_form)
    central = build(system, "multiple", guess, variables="central")
    about_start = build(system, "multiple", guess, variables="moments")   # integrators: not in the means
    assert central.transcription == "multiple" and central.method.name == "central"
    g_central = ca.Function("g", [central.x], [central.g])
    g_start = ca.Function("g", [about_start.x], [about_start.g])
    for seed in range(2):
        controls = _controls(system, seed)
        g = np.array(g_central(central.start(system, controls))).ravel()
        reference = np.array(g_start(about_start.start(system, controls))).ravel()
        assert np.max(np.abs(g[: central.n_dynamics])) < 1e-9
        rows, expected = g[central.n_dynamics:], reference[about_start.n_dynamics:]
        assert np.allclose(rows, expected, rtol=1e-7, atol=1e-9 * max(1.0, np.max(np.abs(expected))))


def test_the_angle_frame_maps_sample_moments_exactly():
    """The frame maps are identities of polynomials on the circle, so they hold for the
    moments of any sample: the raw sample moments of (x, y, theta, cos theta, sin theta)
    mapped into the frame at phi are the sample moments of (x, y, theta - phi,
    1 - cos(theta - phi), sin(theta - phi)), and back; in a frame at the angle's mean the
    versine's mean is of the size of the angle's variance, not of 1."""
    system = compile_problem(load_problem(HOMOTOPY / "unicycle_ellipse.yaml"))
    rotation = rotation_of(system)
    assert rotation is not None
    rng = np.random.default_rng(3)
    x, y = rng.normal(0.4, 0.1, 4000), rng.normal(-0.2, 0.05, 4000)
    theta = 2.0 + rng.gamma(2.0, 0.05, 4000)              # skewed, far from 0

    def moments(*atoms):
        return np.array([np.mean(np.prod([v**e for v, e in zip(atoms, a)], axis=0)) for a in system.basis])

    raw = moments(x, y, theta, np.cos(theta), np.sin(theta))
    phi = np.array([theta.mean()])
    d = theta - phi[0]
    frame = moments(x, y, d, 1 - np.cos(d), np.sin(d))
    assert np.allclose(rotation.numeric(True, phi, raw), frame, rtol=1e-10, atol=1e-13)
    assert np.allclose(rotation.numeric(False, phi, frame), raw, rtol=1e-10, atol=1e-13)
    assert 0 < frame[system.basis_index[(0, 0, 0, 1, 0)]] < 0.01


def _two_moments(problem):
    """integrator_post with Cantelli's bound: under its default bound the double integrator
    gets four moments of q (415 moments in all), and multiple shooting would carry them all
    per step; its two-moment rows are what these tests exercise."""
    return problem.with_bound("cantelli")


def _far_away(text: str) -> str:
    """integrator_post moved 4 km east and 2.5 km south (its initial means, post and goal)."""
    for old, new in (("\n  x: {dist: normal, mean: 0,", "\n  x: {dist: normal, mean: 4000,"),
                     ("\n  y: {dist: normal, mean: 0,", "\n  y: {dist: normal, mean: -2500,"),
                     ("(x - 1 - cx)**2 + (y - cy)**2", "(x - 4001 - cx)**2 + (y + 2500 - cy)**2"),
                     ("(x - 2)**2 + y**2", "(x - 4002)**2 + (y + 2500)**2")):
        assert old in text
        text = text.replace(old, new)
    return text


@pytest.mark.slow
def test_multiple_shooting_finds_the_plan_round_a_post_far_from_the_origin():
    """integrator_post, 4.7 km from the origin: in moments about the start IPOPT failed from
    both sides' starts (at the origin too: it leaves even single shooting's optimum), and in
    central moments both reached the plan. Its controls move only the means, so multiple
    shooting's variables are the means (riskplan.nlp.means): both starts reach the plan
    single shooting finds at the origin."""
    single = solve(compile_problem(_two_moments(load_problem(POST))), "single")
    system = compile_problem(_two_moments(problem_from_text(_far_away(POST.read_text()))))
    multiple = solve(system, "multiple", max_iter=200, jobs=1)
    assert single.status == multiple.status == "solved"
    assert multiple.objective == pytest.approx(single.objective, rel=1e-5)
    # the problem is mirror-symmetric: the two sides cost the same to rounding, either may be kept
    assert np.allclose(np.abs(multiple.controls), np.abs(single.controls), atol=1e-3)
    assert all(s["certified"] for s in multiple.starts)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["unicycle_offset_post", "unicycle_ellipse", "unicycle_gap"])
def test_multiple_shooting_finds_the_plan_of_a_turning_unicycle(name):
    """About the start multiple shooting fails from both starts of each (1000 iterations
    without the heading's frame). unicycle_offset_post: in central moments, with the
    heading's sin and cos in a frame at its mean, both starts converge. unicycle_ellipse
    (an ellipse centred on the straight path): with the quadratic rows IPOPT wandered off
    from both and reached the plan through looser risks first (riskplan.solve.continuation);
    with the smooth rows both converge directly. unicycle_gap: through a gap 300 m from the
    origin, its start heading off the line."""
    system = compile_problem(load_problem(HOMOTOPY / f"{name}.yaml"))
    assert TRANSCRIPTIONS["multiple"].fallback(system) == "central"
    single = solve(system, "single")
    multiple = solve(system, "multiple")
    assert single.status == multiple.status == "solved"
    assert multiple.objective == pytest.approx(single.objective, rel=1e-5)
    assert all(s["certified"] for s in multiple.starts)


@pytest.mark.slow
def test_multiple_shooting_plans_a_unicycle_far_from_the_origin_as_single_shooting_does():
    """5 km east and 3 km south of the origin, a post right on the straight path, Laplace
    speed noise, per-step risk 0.005: both sides' starts converge in central moments (the
    heading's first) to single shooting's plan, and Monte Carlo does not refute it."""
    problem = load_problem(HOMOTOPY / "unicycle_far_post.yaml")
    system = compile_problem(problem)
    single, multiple = solve(system, "single"), solve(system, "multiple")
    assert single.status == multiple.status == "solved"
    assert multiple.objective == pytest.approx(single.objective, rel=1e-4)
    assert all(s["certified"] for s in multiple.starts)
    assert_confirmed(problem, multiple.controls)


@pytest.mark.parametrize("path, first", [(HOMOTOPY / "unicycle_offset_post.yaml", "central"),
                                         (PROBLEMS / "underwater_feasible.yaml", "about the start")])
def test_a_start_tries_central_moments_first_where_a_state_is_an_angle(path, first, monkeypatch):
    """About the start an angle's sin and cos move far from their start as it turns: there a
    start goes to central moments first, elsewhere to the moments about the start."""
    import importlib

    fromstart = importlib.import_module("riskplan.solve.fromstart")
    tried: list[str] = []
    main_solve, as_built = fromstart.main_solve, fromstart.Solvers.solve

    def recorded_main_solve(*args, **kwargs):
        tried.append(kwargs.get("variables") or "about the start")
        return main_solve(*args, **kwargs)

    def recorded_solve(self, x0):
        tried.append("about the start")
        return as_built(self, x0)

    monkeypatch.setattr(fromstart, "main_solve", recorded_main_solve)
    monkeypatch.setattr(fromstart.Solvers, "solve", recorded_solve)
    system = compile_problem(load_problem(path))
    assert TRANSCRIPTIONS["multiple"].fallback(system) == "central"
    result = solve(system, "multiple", starts=1, jobs=1)
    assert result.status == "solved" and tried[0] == first


@pytest.mark.parametrize("bound", ["vp", "cantelli"])
def test_the_smooth_row_is_never_looser_than_the_sqrt_row_and_rises_with_the_mean_everywhere(bound):
    """Central moments write each chance constraint as the smooth row E[q] - kappa h(E[q^2]):
    where E[q^2] >= 0 it is at most the sqrt row (so it certifies nothing the sqrt row would
    not) and equal to it to 1e-8 where E[q^2] is of the guess's scale (1), to 1e-6 at 1% of it; where
    E[q^2] < 0 (moments of no distribution, as multiple shooting's iterates may carry) it is
    finite; and it rises with E[q] at slope 1 everywhere, where the quadratic pair's first
    row is flat at E[q] = 0 (the stationary point of infeasibility IPOPT stopped at)."""
    from riskplan import bounds
    from riskplan.nlp.transcription import DELTA

    a, b = ca.SX.sym("a"), ca.SX.sym("b")
    kappa = bounds.kappa(0.05, bound)
    rule = bounds.get(bound)
    (smooth,) = rule.rows(a, b, kappa, "smooth", DELTA, 0.0)
    quadratic = rule.rows(a, b, kappa, "quadratic", DELTA, 0.0)[0]
    f = ca.Function("f", [a, b], [smooth, ca.gradient(smooth, a), ca.gradient(quadratic, a)])
    for mean in np.linspace(-2.0, 2.0, 21):
        for second in np.concatenate([np.linspace(-3.0, -1e-6, 7), np.geomspace(1e-6, 9.0, 12)]):
            value, slope, _ = (float(v) for v in f(mean, second))
            assert np.isfinite(value) and slope == pytest.approx(1.0)
            if second >= 0:
                sqrt_row = mean - kappa * np.sqrt(second + DELTA)
                assert value <= sqrt_row + 1e-15
                if second >= 0.01:   # the guess's scale is 1: within kappa eps^2 / (8 E[q^2]^1.5)
                    assert value == pytest.approx(sqrt_row, abs=1e-6 if second < 1 else 1e-8)
    assert float(f(0.0, 1.0)[2]) == 0.0


def test_central_moments_find_both_plans_past_two_posts():
    """unicycle_two_posts, multiple shooting in central moments at the file's risks: from
    the steered start past both posts on one side IPOPT converges to single shooting's plan
    (24.0790; with the quadratic pair it stopped at "Infeasible_Problem_Detected" or ran
    out of 300 iterations from each of the four starts), and from the slalom's start to the
    slalom's plan."""
    from riskplan.solve.ipopt import solve_program
    from riskplan.solve.planner import shared_starts
    from riskplan.solve.starts import realized

    system = compile_problem(load_problem(HOMOTOPY / "unicycle_two_posts.yaml"))
    single = solve(system, "single")
    guess, starts = shared_starts(system, None, 0)
    costs = {}
    for start in starts:
        if start.label in ("post1 left, post2 left", "post1 left, post2 right"):
            program = build(system, "multiple", realized(system, guess, start).controls, variables="central")
            attempt, _ = solve_program(program, max_iter=150)
            assert attempt.solver_status == "Solve_Succeeded", start.label
            costs[start.label] = attempt.objective
    assert costs["post1 left, post2 left"] == pytest.approx(single.objective, rel=1e-6)
    assert costs["post1 left, post2 right"] > single.objective * 1.5   # the slalom costs more
