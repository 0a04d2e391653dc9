"""The baselines (``--method gaussian|scenario``): their models, their honesty (never
certified, judged by verify like any plan), their options, and ``riskplan compare``."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ASSETS, PROBLEMS

import riskplan
from riskplan.errors import InputError
from riskplan.methods import scenario
from riskplan.methods.base import per_step_risks
from riskplan.verify.binomial import clopper_pearson
from riskplan.verify.montecarlo import simulate

#: linear dynamics, Gaussian noise and initial state, a half-plane obstacle linear in the
#: state and its Gaussian parameter: the Gaussian model is exact here, far from the origin
LINEAR_GAUSSIAN = """
name: linear-gaussian
horizon: {steps: 8, dt: 0.25}
states: [x, y, vx, vy]
controls:
  ax: {low: -3, high: 3}
  ay: {low: -3, high: 3}
noise:
  wx: {dist: normal, mean: 0, std: 0.2}
  wy: {dist: normal, mean: 0.05, std: 0.3}
dynamics:
  x: x + dt*vx
  y: y + dt*vy
  vx: vx + dt*(ax + wx)
  vy: vy + dt*(ay + wy)
initial:
  x: {dist: normal, mean: 800, std: 0.05}
  y: {dist: normal, mean: -300, std: 0.05}
  vx: {dist: normal, mean: 0, std: 0.02}
  vy: {dist: normal, mean: 0, std: 0.02}
parameters:
  c: {dist: normal, mean: 0.3, std: 0.05}
risk: 0.05
obstacles:
  - name: wall              # unsafe above the line y = -300 + 0.3 + c
    p: -300 + 0.3 + c - y
goal: {p: (x - 801)**2 + (y + 299.45)**2 - 0.8**2, risk: 0.2}
cost: {stage: ax**2 + ay**2}
"""


@pytest.fixture(scope="module")
def linear():
    return riskplan.parse_problem(LINEAR_GAUSSIAN)


@pytest.fixture(scope="module")
def roomy():
    """The goal further from the wall, so that the scenario method's CVaR rows (stricter than
    the chance constraints) leave room for a plan with a few dozen scenarios."""
    return riskplan.parse_problem(LINEAR_GAUSSIAN.replace("299.45", "299.9"))


@pytest.fixture(scope="module")
def linear_gaussian_plan(linear):
    return riskplan.solve(linear, method="gaussian")


def test_gaussian_model_is_exact_for_linear_gaussian(linear, linear_gaussian_plan):
    """Its risk of the half-plane at every step is the true one (Monte Carlo within its
    99.9% interval), and the plan holds the risk where the constraint binds."""
    sol = linear_gaussian_plan
    assert sol.status == "solved" and sol.document["certified"] is False
    estimated = np.array(sol.risk_bounds["obstacles"]["wall"])
    counts, _ = simulate(linear, sol.controls, 200_000, seed=3)
    hits = counts.obstacle_hits["wall"][1:]
    for k, (e, h) in enumerate(zip(estimated, hits)):
        lo, hi = clopper_pearson(int(h), 200_000)
        assert lo - 1e-4 <= e <= hi + 1e-4, (k, e, h)
    assert estimated.max() == pytest.approx(0.05, rel=1e-3)  # the wall binds


def test_gaussian_misjudges_non_gaussian_noise_and_verify_says_so():
    """underwater_feasible's uniform noise and heading: the Gaussian plan claims a goal miss
    of 0.1 that Monte Carlo refutes; verify fails it like any other plan."""
    problem = riskplan.load_problem(PROBLEMS / "underwater_feasible.yaml")
    sol = riskplan.solve(problem, method="gaussian")
    assert sol.status == "solved"
    assert sol.risk_bounds["goal"] == pytest.approx(0.1, abs=1e-4)
    report = riskplan.verify(problem, sol, samples=20_000, seed=1)
    assert not report.passed
    assert report.goal["miss_ci"][0] > 0.1
    assert report.document["method"] == "gaussian"
    assert report.document["tightness"]["worst"] is None  # an estimate is not a bound to compare


def test_scenario_plan_holds_on_its_own_scenarios(roomy):
    """At the plan, at most a fraction risk of the drawn scenarios violate each constraint
    (what the CVaR rows imply), and the plan is a function of the seed."""
    sol = riskplan.solve(roomy, method="scenario", scenarios=60, seed=4)
    assert sol.status == "solved" and sol.document["certified"] is False
    assert sol.document["scenarios"] == 60
    for name, values in sol.risk_bounds["obstacles"].items():
        assert max(values) <= roomy.obstacles[0].risk + 1e-12, name
    assert sol.risk_bounds["goal"] <= roomy.goal.risk + 1e-12
    again = riskplan.solve(roomy, method="scenario", scenarios=60, seed=4, jobs=1)
    assert np.array_equal(again.controls, sol.controls)
    other = riskplan.solve(roomy, method="scenario", scenarios=60, seed=5)
    assert not np.allclose(other.controls, sol.controls, atol=1e-6)


def test_scenarios_are_not_verify_samples(linear):
    """The scenario stream is its own: the drawn initial states differ from verify's."""
    drawn = scenario.draw(linear, 50, 0)
    rng = np.random.default_rng(np.random.SeedSequence(0).spawn(1)[0])
    first = linear.initial["x"].sample(rng, 50)
    assert not np.allclose(drawn["x0"][0], first)


def test_scenario_cost_is_the_sample_mean_of_the_cost(roomy):
    """The objective of a plan is the mean over the scenarios of the summed stage costs (the
    cost here depends on the controls only, so it is exact)."""
    sol = riskplan.solve(roomy, method="scenario", scenarios=40)
    assert sol.objective == pytest.approx(float(np.sum(sol.controls**2)), rel=1e-8)


def test_baseline_round_an_obstacle_on_the_straight_line():
    """The baselines start from the moment planner's starts: round a post on the line."""
    problem = riskplan.load_problem(ASSETS / "homotopy" / "integrator_post.yaml")
    for method in ("gaussian", "scenario"):
        sol = riskplan.solve(problem, method=method, **({"scenarios": 50} if method == "scenario" else {}))
        assert sol.status == "solved", (method, sol.message)
        assert len(sol.starts) >= 2
        assert all("constraints_hold" in s for s in sol.document["starts"])


def test_mission_risk_is_split_evenly_for_the_baselines(linear):
    import dataclasses

    problem = dataclasses.replace(linear, mission_risk=0.04)
    assert per_step_risks(problem) == {"wall": pytest.approx(0.04 / 8)}


@pytest.mark.parametrize("kwargs, message", [
    ({"method": "gaussian", "bound": "cantelli"}, "--bound"),
    ({"method": "scenario", "order": 4}, "--order"),
    ({"method": "gaussian", "scenarios": 10}, "--scenarios"),
    ({"method": "bayes"}, "unknown method"),
    ({"method": "scenario", "min_risk": True}, "--min-risk"),
])
def test_options_that_do_not_apply_are_refused(linear, kwargs, message):
    with pytest.raises(InputError, match=message):
        riskplan.solve(linear, **kwargs)


def test_cli_baseline(cli, tmp_path):
    target = tmp_path / "plan.json"
    r = cli("solve", PROBLEMS / "underwater_feasible.yaml", "--method", "gaussian", "-o", target)
    assert r.code == 0, r.stderr
    assert "certifies nothing for the true system" in r.stderr
    doc = json.loads(target.read_text())
    assert doc["method"] == "gaussian" and doc["certified"] is False
    assert set(doc["certification"].values()) == {"not certified: Gaussian approximation (linearized covariance, "
                                                 "normal quantiles)"}
    assert cli("verify", PROBLEMS / "underwater_feasible.yaml", target, "-n", "20000").code == 1
    bad = cli("solve", PROBLEMS / "underwater_feasible.yaml", "--method", "gaussian", "--bound", "vp", "-o",
              tmp_path / "x.json")
    assert bad.code == 2 and "--bound" in bad.stderr


def test_cli_baseline_infeasible_is_exit_3(cli, tmp_path):
    """A goal inside an obstacle: the baseline's own constraints cannot hold."""
    r = cli("solve", ASSETS / "goal_in_obstacle.yaml", "--method", "gaussian", "-o", tmp_path / "g.json")
    assert r.code == 3, r.stderr
    assert json.loads((tmp_path / "g.json").read_text())["status"] == "infeasible"


def test_compare_json(cli, tmp_path):
    r = cli("compare", PROBLEMS / "underwater_feasible.yaml", "--methods", "moments,gaussian", "-n", "20000",
            "--json")
    assert r.code == 0, r.stderr
    doc = json.loads(r.stdout)
    rows = {row["method"]: row for row in doc["rows"]}
    assert set(rows) == {"moments", "gaussian"}
    assert rows["moments"]["certified"] and rows["moments"]["risks_hold"]
    assert not rows["gaussian"]["certified"] and not rows["gaussian"]["risks_hold"]
    # the exact expected cost of the moment plan is its objective
    assert rows["moments"]["expected_cost"] == pytest.approx(rows["moments"]["objective"], rel=1e-6)
    assert cli("compare", PROBLEMS / "underwater_feasible.yaml", "--methods", "bayes").code == 2
    assert cli("compare", PROBLEMS / "underwater_feasible.yaml", "--methods", "gaussian", "--bound", "vp").code == 2
    cantelli = cli("compare", PROBLEMS / "underwater_feasible.yaml", "--methods", "moments", "--bound", "cantelli",
                   "-n", "5000", "--json")
    assert cantelli.code == 0 and json.loads(cantelli.stdout)["rows"][0]["bounds"] == ["cantelli"]


def test_sweep_over_methods(cli):
    r = cli("sweep", PROBLEMS / "underwater_feasible.yaml", "--set", "method=moments,gaussian", "-n", "5000",
            "-o", "-", "--jobs", "1")
    assert r.code == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith("method,status")
    assert [line.split(",")[0] for line in lines[1:]] == ["moments", "gaussian"]
    bad = cli("sweep", PROBLEMS / "underwater_feasible.yaml", "--set", "method=bayes", "-o", "-")
    assert bad.code == 2 and "methods: moments, gaussian, scenario" in bad.stderr


def test_compare_on_a_far_heavy_tailed_problem(cli):
    """A unicycle at (3000, 700) m past a post on its straight line, Laplace and beta noise:
    every method solves, only the moment plan is certified, and it holds under Monte Carlo."""
    r = cli("compare", ASSETS / "methods" / "far_post.yaml", "-n", "20000", "--json", "--jobs", "1")
    assert r.code == 0, r.stderr
    rows = {row["method"]: row for row in json.loads(r.stdout)["rows"]}
    assert all(row["status"] == "solved" for row in rows.values())
    assert [m for m, row in rows.items() if row["certified"]] == ["moments"]
    assert rows["moments"]["risks_hold"]


def test_plot_of_a_baseline_plan_draws_no_bound(cli, tmp_path, monkeypatch):
    """Its estimates are not drawn as certified bounds, and the title says it is not certified."""
    from riskplan.report import plots

    seen = {}

    def spy(problem, mean, samples, output, title, risk_bounds=None, counts=None):
        seen.update(title=title, risk_bounds=risk_bounds)

    monkeypatch.setattr(plots, "plot_plan", spy)
    target = tmp_path / "g.json"
    assert cli("solve", PROBLEMS / "underwater_feasible.yaml", "--method", "gaussian", "-o", target, "-q").code == 0
    assert cli("plot", PROBLEMS / "underwater_feasible.yaml", target, "-o", tmp_path / "g.png", "-q").code == 0
    assert seen["risk_bounds"] is None and "not certified" in seen["title"]


def test_a_moments_solve_does_not_load_the_baselines():
    """Their modules (and scipy, which the Gaussian quantiles need) are imported only when a
    baseline is asked for: loading them cost every solve 0.17 s."""
    import subprocess
    import sys

    code = ("import sys, riskplan\nfrom riskplan.options import SolveOptions\nSolveOptions(method='moments')\n"
            "riskplan.load_problem(sys.argv[1])\n"
            "print('scipy' in sys.modules, 'riskplan.methods.gaussian' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code, str(PROBLEMS / "underwater_feasible.yaml")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["False", "False"]
