"""Long horizons start from the plan of the same problem on a coarse horizon
(riskplan.solve.coarse): the plan does not change, Monte Carlo confirms it, a coarse plan
that is not certified (or whose fine solve fails) falls back to the ordinary starts, and
``auto`` takes multiple shooting only where its Newton step is the cheaper."""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest
from conftest import ASSETS, PROBLEMS, assert_confirmed

from riskplan import api
from riskplan.compile import compile_problem
from riskplan.nlp.transcription import auto_transcription
from riskplan.solve.coarse import COARSE_STEPS, LONG_HORIZON, held
from riskplan.spec import load_problem, problem_from_text
from riskplan.status import Status

LONG = ASSETS / "long"


def _with_steps(path, steps: int):
    text = path.read_text()
    problem = load_problem(path)
    old = f"steps: {problem.steps}, dt: {problem.dt:g}"
    assert old in text
    return problem_from_text(text.replace(old, f"steps: {steps}, dt: {problem.steps * problem.dt / steps!r}"),
                             f"{path.stem}-{steps}.yaml")


def test_held_controls_keep_each_coarse_step_over_the_fine_steps_it_spans():
    coarse = np.column_stack([np.arange(10.0), -np.arange(10.0)])
    fine = held(coarse, 48)
    assert fine.shape == (48, 2)
    assert fine[0, 0] == 0 and fine[-1, 0] == 9 and np.all(np.diff(fine[:, 0]) >= 0)
    counts = np.bincount(fine[:, 0].astype(int))
    assert set(counts) <= {4, 5} and counts.sum() == 48
    np.testing.assert_array_equal(fine[:, 1], -fine[:, 0])
    np.testing.assert_array_equal(held(coarse, 10), coarse)


def test_a_coarse_horizon_keeps_the_total_time_and_has_its_own_cache_key():
    problem = load_problem(LONG / "unicycle_long.yaml")
    coarse = problem.with_horizon(COARSE_STEPS)
    assert coarse.steps == COARSE_STEPS
    assert coarse.steps * coarse.dt == pytest.approx(problem.steps * problem.dt)
    assert coarse.sha256 != problem.sha256 and problem.with_horizon(COARSE_STEPS).sha256 == coarse.sha256
    guesses = ", ".join(["0.1"] * 24 + ["-0.1"] * 24)
    text = (LONG / "unicycle_long.yaml").read_text().replace(
        "omega: {low: -2, high: 2}", "omega: {low: -2, high: 2, guess: [" + guesses + "]}")
    per_step = problem_from_text(text, "guessed.yaml").with_horizon(COARSE_STEPS)
    guess = next(c.guess for c in per_step.controls if c.name == "omega")
    assert guess == [0.1] * 5 + [-0.1] * 5


@pytest.mark.parametrize("name", ["unicycle_long.yaml", "integrator_far.yaml"])
def test_a_long_horizon_gets_the_same_plan_with_or_without_the_coarse_start(name):
    problem = load_problem(LONG / name)
    assert problem.steps >= LONG_HORIZON
    with_coarse = api.solve(problem)
    without = api.solve(problem, coarse=False)
    assert with_coarse.solved and without.solved
    coarse = with_coarse.document["coarse"]
    assert coarse["steps"] == COARSE_STEPS
    assert coarse["used"] == (coarse["status"] == "solved")
    assert "coarse" not in without.document
    assert with_coarse.objective == pytest.approx(without.objective, rel=1e-5)
    np.testing.assert_allclose(with_coarse.controls, without.controls, atol=2e-3)
    assert_confirmed(problem, with_coarse.controls, seed=5)


def test_a_fine_solve_from_the_coarse_plan_that_fails_falls_back_to_the_usual_starts(monkeypatch):
    module = sys.modules["riskplan.solve"]
    real = module.solve
    calls = []

    def failing_from_the_coarse_plan(system, *args, guess=None, **kwargs):
        calls.append(guess is not None)
        result = real(system, *args, guess=guess, **kwargs)
        return dataclasses.replace(result, status=Status.SOLVER_FAILED) if guess is not None else result

    monkeypatch.setattr(module, "solve", failing_from_the_coarse_plan)
    problem = load_problem(LONG / "unicycle_long.yaml")
    solution = api.solve(problem)
    assert calls == [False, True, False]   # the coarse solve, the fine one from its plan, the fallback
    assert solution.solved
    assert solution.document["coarse"] == {**solution.document["coarse"], "status": "solved", "used": False}
    assert_confirmed(problem, solution.controls, seed=5)


def test_multiple_shooting_from_the_coarse_plan_reaches_the_single_shooting_plan():
    problem = _with_steps(PROBLEMS / "underwater_feasible.yaml", 40)
    single = api.solve(problem, transcription="single")
    multiple = api.solve(problem, transcription="multiple")
    assert single.solved and multiple.solved
    assert multiple.document["nlp"]["transcription"] == "multiple" and multiple.document["coarse"]["used"]
    assert multiple.objective == pytest.approx(single.objective, rel=1e-5)


def test_auto_takes_multiple_shooting_from_a_near_start_only_where_its_step_is_cheaper():
    long_few_moments = compile_problem(_with_steps(PROBLEMS / "underwater_feasible.yaml", 320))
    short_few_moments = compile_problem(_with_steps(PROBLEMS / "underwater_feasible.yaml", 40))
    long_many_moments = compile_problem(_with_steps(PROBLEMS / "ground_vehicle.yaml", 320))
    assert auto_transcription(long_few_moments, near=True) == "multiple"
    assert auto_transcription(short_few_moments, near=True) == "single"
    assert auto_transcription(long_many_moments, near=True) == "single"
    assert long_many_moments.size > 2 * long_few_moments.size
    for system in (long_few_moments, short_few_moments, long_many_moments):
        assert auto_transcription(system) == "single"


def test_the_cli_reports_the_coarse_start_and_can_do_without_it(cli, tmp_path):
    out = tmp_path / "plan.json"
    result = cli("solve", LONG / "unicycle_long.yaml", "-o", out)
    assert result.code == 0 and "coarse start" in result.stdout and "10 steps of 0.3" in result.stdout
    result = cli("solve", LONG / "unicycle_long.yaml", "-o", out, "--no-coarse")
    assert result.code == 0 and "coarse start" not in result.stdout + result.stderr


def test_a_key_of_another_distribution_names_this_ones_keys(cli, tmp_path):
    text = (LONG / "integrator_far.yaml").read_text()
    path = tmp_path / "bad.yaml"
    path.write_text(text.replace("{dist: laplace, loc: 0, scale: 0.04}", "{dist: laplace, mean: 0, scale: 0.04}", 1))
    result = cli("check", path)
    assert result.code == 2 and "did you mean 'loc'?" in result.stderr and "did you mean 'mean'" not in result.stderr
    path.write_text(text.replace("{dist: laplace, loc: 0, scale: 0.04}", "{dist: laplace, width: 0, scale: 0.04}", 1))
    result = cli("check", path)
    assert result.code == 2 and "unknown key 'width' for a laplace distribution" in result.stderr
    assert "laplace takes: loc, scale" in " ".join(result.stderr.split())
