"""Certificates that hold on any user's problem: map coordinates, impossible moments, tiny
risks. A shifted problem is the same problem (tests/shifting.py), so its bounds and plan
must be the original's; a certified plan must never be refuted by Monte Carlo."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import PROBLEMS, roughen_certification
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shifting import shift_problem

from riskplan.bounds import risk_bound
from riskplan.compile import compile_problem
from riskplan.compile.centre import bind
from riskplan.solve import solve
from riskplan.solve.certify import certify
from riskplan.spec import problem_from_text
from riskplan.verify.binomial import clopper_pearson
from riskplan.verify.montecarlo import simulate

POSITIONS = {
    "underwater_feasible.yaml": ("x", "y"),
    "aerial.yaml": ("x", "y", "z"),
    "ground_vehicle.yaml": ("x", "y"),
}

INTEGRATOR = """
name: integrator-2d
horizon: {steps: 10, dt: 0.1}
states: [x, y]
controls: {vx: {}, vy: {}}
noise:
  wx: {dist: uniform, low: -0.05, high: 0.05}
  wy: {dist: uniform, low: -0.05, high: 0.05}
dynamics:
  x: x + dt*(vx + wx)
  y: y + dt*(vy + wy)
initial:
  x: {dist: uniform, low: -0.05, high: 0.05}
  y: {dist: uniform, low: -0.05, high: 0.05}
risk: 0.1
bound: cantelli
obstacles:
  - {name: rock, p: (x - 0.5)**2 + y**2 - 0.2**2}
goal: {p: (x - 1)**2 + y**2 - 0.2**2}
cost: {stage: vx**2 + vy**2}
"""

# one state, one step, far from the origin (the measurement: E[q^2] came out -512)
ONE_STATE = """
name: one-state
horizon: {steps: 1, dt: 1}
states: [x]
controls: {u: {}}
initial: {x: {dist: constant, value: X0}}
parameters: {w: {dist: beta, a: 2, b: 5}}
risk: 0.1
bound: cantelli
dynamics: {x: x + u}
obstacles:
  - {name: wall, p: (x - X0 + 1)**2 - (w + 1)**2}
cost: {stage: u**2}
"""

# travels 100 units in 10 steps past a post beside its straight path
TRAVEL = """
name: travel-100
horizon: {steps: 10, dt: 1}
states: [x, y]
controls: {vx: {guess: 10}, vy: {}}
noise:
  wx: {dist: normal, mean: 0, std: 0.05}
  wy: {dist: laplace, loc: 0, scale: 0.04}
dynamics:
  x: x + dt*(vx + wx)
  y: y + dt*(vy + wy)
initial:
  x: {dist: uniform, low: -0.1, high: 0.1}
  y: {dist: uniform, low: -0.1, high: 0.1}
parameters: {c: {dist: normal, mean: 0.3, std: 0.05}}
risk: 0.05
bound: cantelli
obstacles:
  - {name: post, p: (x - 50)**2 + (y - c)**2 - 0.5**2}
goal: {p: (x - 100)**2 + y**2 - 0.8**2, risk: 0.1}
cost: {stage: vx**2 + vy**2}
"""


def _shipped(name: str) -> str:
    return (PROBLEMS / name).read_text()


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-12)))


@pytest.fixture(scope="module")
def original_plans():
    """Each problem solved once in its own coordinates."""
    plans = {}
    for name in POSITIONS:
        result = solve(compile_problem(problem_from_text(_shipped(name), name)))
        plans[name] = result
    plans["integrator"] = solve(compile_problem(problem_from_text(INTEGRATOR)))
    return plans


def _texts():
    yield from ((name, _shipped(name), POSITIONS[name]) for name in POSITIONS)
    yield "integrator", INTEGRATOR, ("x", "y")


@pytest.mark.slow
@pytest.mark.parametrize("offset", [1e1, 1e2, 1e3, 1e4])
def test_shifted_problems_give_the_same_bounds(original_plans, offset):
    for name, text, states in _texts():
        controls = original_plans[name].controls
        shifted = shift_problem(text, {s: offset * (1 + 0.37 * i) for i, s in enumerate(states)})
        a = certify(compile_problem(problem_from_text(text)), controls)
        b = certify(compile_problem(problem_from_text(shifted)), controls)
        for ca, cb in zip(a.constraints, b.constraints):
            assert _relative(cb.values, ca.values) < 1e-9, (name, ca.name, offset)
            assert cb.certified == ca.certified


@pytest.mark.slow
@pytest.mark.parametrize("offset", [1e2, 1e4])
def test_shifted_problems_solve_to_the_same_plan(original_plans, offset):
    for name, text, states in _texts():
        original = original_plans[name]
        shifted = shift_problem(text, {s: -offset * (1 + 0.5 * i) for i, s in enumerate(states)})
        result = solve(compile_problem(problem_from_text(shifted)))
        assert result.status == original.status == "solved", (name, result.message)
        assert abs(result.objective - original.objective) <= 1e-6 * abs(original.objective), name


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(offset=st.floats(-5e4, 5e4), u=st.floats(0.3, 1.5))
def test_far_coordinates_keep_the_moments_possible(offset, u):
    """The issue's one-state example at any offset: the same bound as at the origin."""
    here = certify(compile_problem(problem_from_text(ONE_STATE.replace("X0", "0"))), np.array([[u]]))
    there = certify(compile_problem(problem_from_text(ONE_STATE.replace("X0", repr(offset)))), np.array([[u]]))
    assert _relative(there.constraints[0].values, here.constraints[0].values) < 1e-7


def test_one_state_far_away_is_solved_and_confirmed():
    text = ONE_STATE.replace("X0", "30000")
    problem = problem_from_text(text)
    result = solve(compile_problem(problem))
    assert result.status == "solved"
    assert result.controls[0, 0] == pytest.approx(0.720, abs=2e-3)
    counts, _ = simulate(problem, result.controls, 400_000, seed=1)
    _, upper = clopper_pearson(int(counts.obstacle_hits["wall"][1]), 400_000)
    assert upper <= 0.1


def test_raw_coordinates_far_away_certify_nothing():
    """Without centring (reference 0) the moments at 30000 are garbage: the certificate's
    error estimate sees it and certifies nothing, instead of the old 'bound 0.0000'."""
    system = compile_problem(problem_from_text(ONE_STATE.replace("X0", "30000")))
    raw = bind(system, np.zeros((2, 1)))
    cert = certify(raw, np.array([[0.72]]))  # certify re-centres: the verdict holds
    assert cert.constraints[0].upper[0] == pytest.approx(0.1002, abs=1e-3)
    from riskplan.solve.certify import propagate_with_error
    from riskplan.solve.rows import row_values

    m, e = propagate_with_error(raw, np.array([[0.72]]))
    c = raw.constraints[0]
    second, second_err = row_values(c.second, c.second_mag, m, e, c.steps)
    assert second_err[0] > abs(second[0])  # the error estimate exposes the lost digits


@pytest.mark.slow
def test_map_frame_underwater_is_solved():
    text = shift_problem(_shipped("underwater_feasible.yaml"), {"x": 120.0, "y": -45.0})
    result = solve(compile_problem(problem_from_text(text)))
    assert result.status == "solved", result.message


@pytest.mark.slow
def test_a_long_journey_is_certified_and_confirmed():
    problem = problem_from_text(TRAVEL)
    result = solve(compile_problem(problem))
    assert result.status == "solved", result.message
    counts, _ = simulate(problem, result.controls, 400_000, seed=2)
    hits = counts.obstacle_hits["post"][1:]
    for k, h in enumerate(hits, start=1):
        assert clopper_pearson(int(h), 400_000)[1] <= 0.05, k
    assert clopper_pearson(400_000 - counts.goal_reached, 400_000)[1] <= 0.1
    # ten units a step against a spread of 0.05: the re-centring from step to step costs
    # digits (about 1e-8 of E[q^2] here), and the error estimate says so; the shifted
    # problem agrees within it
    shifted = shift_problem(TRAVEL, {"x": 2500.0, "y": -730.0})
    again = certify(compile_problem(problem_from_text(shifted)), result.controls)
    for a, b in zip(certify(compile_problem(problem), result.controls).constraints, again.constraints):
        assert np.all(np.abs(b.values - a.values) <= 1e-9 * a.values + (a.upper - a.values) + (b.upper - b.values))
        assert np.all(a.upper - a.values < 1e-6)


@pytest.mark.parametrize("mean, second", [(1.0, -5.0), (1.0, math.nan), (math.nan, 1.0), (1.0, 0.0),
                                          (2.0, 1.0), (1.0, 1.0 - 1e-9)])
def test_impossible_moments_certify_nothing(mean, second):
    for bound in ("vp", "cantelli"):
        assert float(risk_bound(mean, second, bound)) == 1.0


def test_possible_moments_still_certify():
    assert float(risk_bound(1.0, 1.0, "cantelli")) == 0.0  # q = 1 surely
    assert float(risk_bound(1.0, 1.25, "cantelli")) == pytest.approx(0.2)


def test_an_active_constraint_ends_certified_with_room_for_its_error():
    result = solve(compile_problem(problem_from_text(_shipped("underwater_feasible.yaml"))))
    goal = result.bound_check["goal"]
    assert goal["certified"] and goal["upper"] <= 0.1 and goal["error"] >= 0
    assert goal["upper"] > 0.1 * (1 - 1e-4)  # the margin costs (almost) nothing


def test_a_plan_that_misses_its_bounds_by_their_error_is_solved_again_below_it(monkeypatch):
    """Certification errors far above the NLP's margin (as the moments bound has at order 6 on
    aerial): the plan is solved once more aiming below them, and ends certified."""
    roughen_certification(monkeypatch, 1e-5)
    result = solve(compile_problem(problem_from_text(INTEGRATOR)))
    assert result.status == "solved"
    for check in result.bound_check.values():
        assert check["certified"] and check["upper"] <= check["risk"]
        assert check["error"] > 1e-5 and check["value"] < check["risk"] - check["error"]


# a family of Cantelli problems away from the paper's: map frames, heavy tails, bimodal
FAMILY = {
    "map-frame": shift_problem(INTEGRATOR, {"x": 1234.5, "y": -678.9}),
    "heavy-tails": INTEGRATOR.replace("wx: {dist: uniform, low: -0.05, high: 0.05}",
                                      "wx: {dist: laplace, loc: 0, scale: 0.06}").replace(
        "wy: {dist: uniform, low: -0.05, high: 0.05}", "wy: {dist: gamma, shape: 0.5, scale: 0.08, loc: -0.04}"),
    "bimodal-rock": INTEGRATOR.replace(
        "states: [x, y]", "states: [x, y]\nparameters:\n  b: {dist: beta, a: 0.3, b: 0.3, low: -0.1, high: 0.1}",
    ).replace("(x - 0.5)**2 + y**2 - 0.2**2", "(x - 0.5)**2 + (y - b)**2 - 0.2**2"),
    "travel": TRAVEL,
}


@pytest.mark.slow
def test_cantelli_certificates_are_never_refuted():
    samples = 1_000_000
    plans = {}
    for name, text in FAMILY.items():
        problem = problem_from_text(text, name)
        result = solve(compile_problem(problem))
        assert result.status == "solved", (name, result.message)
        plans[name] = (problem, result)
    comparisons = sum(len(p.obstacles) * p.steps + (p.goal is not None) for p, _ in plans.values())
    confidence = 1 - 0.001 / comparisons  # Bonferroni over the family
    for seed, (name, (problem, result)) in enumerate(plans.items()):
        counts, _ = simulate(problem, result.controls, samples, seed=100 + seed)
        for o in problem.obstacles:
            for k in range(1, problem.steps + 1):
                lower, _ = clopper_pearson(int(counts.obstacle_hits[o.name][k]), samples, confidence)
                assert lower <= o.risk, (name, o.name, k)
        if problem.goal is not None:
            lower, _ = clopper_pearson(samples - counts.goal_reached, samples, confidence)
            assert lower <= problem.goal.risk, (name, "goal")


WALL = """
name: u-shaped-wall
horizon: {steps: 1, dt: 1}
states: [x]
controls: {u: {}}
initial: {x: {dist: constant, value: 0}}
parameters: {w: {dist: beta, a: 0.02, b: 0.08}}
risk: 0.1
bound: vp
dynamics: {x: x + u}
obstacles:
  - {name: wall, p: x - w}
cost: {stage: u**2}
"""


def test_vp_on_a_bimodal_q_warns(cli, tmp_path):
    """The issue's measurement: VP certifies u = 0.908, Monte Carlo measures 0.167."""
    path = tmp_path / "wall.yaml"
    path.write_text(WALL)
    out = tmp_path / "wall.json"
    result = cli("solve", path, "-o", out)
    assert result.code == 0
    assert "wall at step 1: q is not unimodal" in result.stderr and "bound: cantelli" in result.stderr
    import json

    doc = json.loads(out.read_text())
    assert any("not unimodal" in w for w in doc["warnings"])
    assert doc["unimodality"][0]["unimodal_rejected"] is True
    verified = cli("verify", path, out, "-n", "200000", "--json")
    report = json.loads(verified.stdout)
    assert verified.code == 1 and report["unimodality"][0]["unimodal_rejected"] is True
    cantelli = tmp_path / "wall_cantelli.yaml"
    cantelli.write_text(WALL.replace("bound: vp", "bound: cantelli"))
    assert cli("solve", cantelli, "-o", tmp_path / "c.json").code == 0
    assert cli("verify", cantelli, tmp_path / "c.json", "-n", "200000").code == 0


def test_verify_judges_a_plan_by_the_bound_it_was_solved_with(cli, tmp_path):
    """A VP file planned with ``--bound cantelli``: the report names Cantelli, and VP's
    unimodality test (of a bound the plan does not use) neither runs nor warns."""
    import json

    path = tmp_path / "wall.yaml"
    path.write_text(WALL)
    out = tmp_path / "wall.json"
    solved = cli("solve", path, "--bound", "cantelli", "-o", out)
    assert solved.code == 0 and "not unimodal" not in solved.stderr
    verified = cli("verify", path, out, "-n", "20000", "--json")
    report = json.loads(verified.stdout)
    assert verified.code == 0 and report["obstacles"]["wall"]["bound_kind"] == "cantelli"
    assert "unimodality" not in report and not any("unimodal" in w for w in report["warnings"])


@pytest.mark.slow
@pytest.mark.parametrize("name", ["underwater_feasible.yaml", "aerial.yaml", "ground_vehicle.yaml"])
def test_shipped_vp_plans_pass_the_dip_test(name):
    from riskplan.verify.unimodality import binding_steps, dip_tests

    problem = problem_from_text(_shipped(name), name)
    result = solve(compile_problem(problem))
    tested = dip_tests(problem, result.controls, binding_steps(result.bound_check))
    assert tested and not any(r.rejected for r in tested)


TINY = """
name: tiny-risk
horizon: {steps: 5, dt: 0.2}
states: [x, y]
controls: {vx: {}, vy: {}}
noise:
  wx: {dist: normal, mean: 0, std: 0.02}
  wy: {dist: normal, mean: 0, std: 0.02}
dynamics:
  x: x + dt*(vx + wx)
  y: y + dt*(vy + wy)
initial:
  x: {dist: uniform, low: -0.02, high: 0.02}
  y: {dist: uniform, low: -0.02, high: 0.02}
risk: 1.0e-5
bound: cantelli
obstacles:
  - {name: rock, p: (x - 0.5)**2 + (y - 30)**2 - 0.1**2}
goal: {p: (x - 1)**2 + y**2 - 0.3**2, risk: 0.1}
cost: {stage: vx**2 + vy**2}
"""


def test_tiny_risks_report_their_resolution(cli, tmp_path):
    import json

    path = tmp_path / "tiny.yaml"
    path.write_text(TINY)
    out = tmp_path / "tiny.json"
    assert cli("solve", path, "-o", out, "--quiet").code == 0
    plain = cli("verify", path, out, "-n", "100000", "--json")
    report = json.loads(plain.stdout)
    assert plain.code == 0 and report["resolution"] == pytest.approx(7.6e-5, rel=0.01)
    from riskplan.verify.binomial import samples_needed

    needed = samples_needed(1e-5)
    assert needed == pytest.approx(7.6 / 1e-5, rel=0.01)
    assert any("below the resolution" in n and f"{needed:,}" in n for n in report["notes"])
    assert report["obstacles"]["rock"]["samples_needed"] == needed
    strict = cli("verify", path, out, "-n", "100000", "--strict")
    assert strict.code == 1
    assert "too few samples to confirm the risk 1e-05" in strict.stderr.replace("\n", " ")


def test_a_tiny_risk_is_judged_relative_to_itself():
    """The old absolute tolerance (1e-6) let a bound of 2e-6 pass a risk of 1e-6."""
    from riskplan.solve.certify import ConstraintCertificate
    from riskplan.solve.planner import certified_violations

    def certificate(upper):
        zeros = np.zeros(1)
        return ConstraintCertificate("rock", "obstacle", "cantelli", 1e-6, [1], np.array([upper]),
                                     np.array([upper]), zeros, zeros)

    assert not certificate(2e-6).certified
    assert certificate(1e-6).certified

    class Cert:
        constraints = [certificate(2e-6)]
        mission_certified = True   # no mission risk

    assert certified_violations(Cert())[0].best == 2e-6


@pytest.mark.slow
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(name=st.sampled_from(sorted(POSITIONS)), exponent=st.floats(1.0, 4.0), sign=st.sampled_from([-1.0, 1.0]))
def test_any_offset_gives_the_same_bounds(original_plans, name, exponent, sign):
    offset = sign * 10.0**exponent
    text = _shipped(name)
    controls = original_plans[name].controls
    shifted = shift_problem(text, {s: offset * (1 - 0.3 * i) for i, s in enumerate(POSITIONS[name])})
    a = certify(compile_problem(problem_from_text(text)), controls)
    b = certify(compile_problem(problem_from_text(shifted)), controls)
    for ca, cb in zip(a.constraints, b.constraints):
        assert _relative(cb.values, ca.values) < 1e-9, (name, ca.name, offset)


def test_unreachable_noise_accuracy_is_an_input_error(cli, tmp_path, monkeypatch):
    from riskplan import moments

    monkeypatch.setattr(moments, "LOGNORMAL_TOLERANCE", 1e-18)
    moments._lognormal_mixed.cache_clear()
    text = _shipped("underwater_feasible.yaml").replace(
        "wth: {dist: uniform, low: -0.1, high: 0.1}", "wth: {dist: lognormal, mu: 0, sigma: 1.5}")
    assert "lognormal" in text
    path = tmp_path / "lognormal.yaml"
    path.write_text(text)
    result = cli("check", path, "--quiet")
    moments._lognormal_mixed.cache_clear()
    assert result.code == 2 and "cannot be computed" in " ".join(result.stderr.split())
