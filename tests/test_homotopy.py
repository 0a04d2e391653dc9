"""Problems with symmetric or several ways round (tests/assets/homotopy): the default solve
finds a certified plan, Monte Carlo confirms it, and it is within 1% of the cheapest plan
started explicitly on each side; multi-start does not depend on the number of processes."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import yaml
from conftest import ROOT, assert_confirmed

from riskplan import api
from riskplan.compile import compile_problem
from riskplan.nlp.means import MeanMultipleShooting
from riskplan.solve import multistart, planner
from riskplan.solve.starts import crossings, starting_points
from riskplan.spec import problem_from_text

HOMOTOPY = ROOT / "tests" / "assets" / "homotopy"
FILES = sorted(p.name for p in HOMOTOPY.glob("*.yaml"))

#: where the obstacles sit along x, for the explicit side guesses of the planar problems
POSTS = {
    "unicycle_ellipse.yaml": [(1.0, 0.45)],
    "unicycle_offset_post.yaml": [(1.0, 0.45)],
    "unicycle_two_posts.yaml": [(0.9, 0.35), (1.9, 0.35)],
    "integrator_post.yaml": [(1.0, 0.45)],
}


def test_there_are_at_least_six_such_problems():
    assert len(FILES) >= 6


def _side_guess(name: str, text: str, sides: tuple[int, ...]) -> str:
    """The file with per-step control guesses that pass each post on the given side (+1
    left, -1 right): a path with a bump of the given height at each post, inverted through
    the dynamics (unicycle: speed and turn rate; integrator: accelerations)."""
    doc = yaml.safe_load(text)
    T, dt = doc["horizon"]["steps"], doc["horizon"]["dt"]
    goal_x = 2.8 if "two_posts" in name else 2.0
    x = np.linspace(0.0, goal_x, T + 1)
    y = sum(side * height * np.exp(-((x - at) / 0.4) ** 2) for side, (at, height) in zip(sides, POSTS[name]))
    if "unicycle" in name:
        dx, dy = np.diff(x), np.diff(y)
        heading = np.arctan2(dy, dx)          # theta_k moves the unicycle from k to k + 1
        heading[0] = 0.0                      # theta_0 is 0
        v = np.hypot(dx, dy) / dt
        omega = np.concatenate([np.diff(heading), [0.0]]) / dt
        guesses = {"v": v, "omega": omega}
    else:
        vx, vy = np.diff(x) / dt, np.diff(y) / dt
        guesses = {"ax": np.diff(np.concatenate([[0.0], vx])) / dt, "ay": np.diff(np.concatenate([[0.0], vy])) / dt}
    for control, values in guesses.items():
        spec = doc["controls"][control]
        values = np.clip(values, spec.get("low", -np.inf), spec.get("high", np.inf))
        spec["guess"] = [float(round(u, 6)) for u in values]
    return yaml.safe_dump(doc, sort_keys=False)


@pytest.mark.slow
@pytest.mark.parametrize("name", FILES)
def test_default_solve_is_certified_confirmed_and_cheapest(name):
    text = (HOMOTOPY / name).read_text()
    problem = problem_from_text(text, name)
    solution = api.solve(problem, cache=False)
    assert solution.solved, solution.message
    assert_confirmed(problem, solution.controls)
    if name not in POSTS:
        return
    explicit = []
    for sides in itertools.product((1, -1), repeat=len(POSTS[name])):
        side_problem = problem_from_text(_side_guess(name, text, sides), name)
        system = compile_problem(side_problem)
        assert not crossings(system, system.guess_controls()), f"the guess for {sides} crosses an obstacle"
        result = planner.solve(system, starts=1)
        if result.status == "solved":
            explicit.append(result.objective)
    assert explicit, "no explicit side solved"
    assert solution.objective <= min(explicit) * 1.01 + 1e-9, (solution.objective, explicit)


def test_a_saddle_guess_is_steered_off_the_line():
    """The straight-line guess through a symmetric obstacle is replaced by starts steered
    past each side, whose twins no longer cross it."""
    system = compile_problem(problem_from_text((HOMOTOPY / "unicycle_ellipse.yaml").read_text()))
    guess = system.guess_controls()
    assert [c.obstacle for c in crossings(system, guess)] == ["ellipse"]
    points = starting_points(system, guess, None, seed=0)
    assert [p.label for p in points] == ["ellipse left", "ellipse right"]
    from riskplan.solve.starts import realized

    for p in points:
        controls = realized(system, guess, p).controls
        assert not crossings(system, controls), p.label
        omega = controls[:, 1]
        assert (omega[:5].mean() > 0) == (p.label.endswith("left"))


def test_three_dimensional_crossings_go_four_ways():
    system = compile_problem(problem_from_text((HOMOTOPY / "point3d_ball.yaml").read_text()))
    straight = np.zeros((system.steps, 3))
    straight[:, 0] = 2.0 / (system.steps * system.dt)   # the straight line to the goal
    points = starting_points(system, straight, None, seed=0)
    assert len(points) == 4 and all(p.label.startswith("ball side") for p in points)


def test_random_starts_depend_only_on_their_index_and_the_seed():
    system = compile_problem(problem_from_text((ROOT / "problems" / "underwater_feasible.yaml").read_text()))
    guess = system.guess_controls()
    three = starting_points(system, guess, 3, seed=4)
    five = starting_points(system, guess, 5, seed=4)
    other = starting_points(system, guess, 3, seed=5)
    assert [p.label for p in five[:3]] == [p.label for p in three]
    assert all(np.array_equal(a.controls, b.controls) for a, b in zip(three, five))
    assert not np.array_equal(three[1].controls, other[1].controls)
    lo = np.array([c["low"] if c["low"] is not None else -math.inf for c in system.controls])
    hi = np.array([c["high"] if c["high"] is not None else math.inf for c in system.controls])
    for p in five:
        assert np.all(p.controls >= lo) and np.all(p.controls <= hi)


@pytest.mark.slow
def test_the_plan_does_not_depend_on_the_number_of_processes():
    problem = problem_from_text((HOMOTOPY / "unicycle_two_posts.yaml").read_text())
    one = api.solve(problem, starts=6, seed=3, jobs=1, cache=False)
    two = api.solve(problem, starts=6, seed=3, jobs=2, cache=False)
    assert one.status == two.status
    assert one.start == two.start
    assert np.array_equal(one.controls, two.controls)
    strip = [{k: v for k, v in s.items() if k != "seconds"} for s in one.starts]
    assert strip == [{k: v for k, v in s.items() if k != "seconds"} for s in two.starts]
    assert len(one.starts) == 6


def test_every_start_is_reported(cli, tmp_path):
    target = tmp_path / "plan.json"
    result = cli("solve", HOMOTOPY / "unicycle_ellipse.yaml", "-o", target, "--starts", "3", "--jobs", "1")
    assert result.code == 0, result.stderr
    import json

    doc = json.loads(target.read_text())
    assert [s["index"] for s in doc["starts"]] == [0, 1, 2]
    assert doc["starts"][2]["label"] == "random 1"
    assert set(doc["starts"][0]) == {"index", "label", "objective", "certified", "solver_status", "iterations",
                                     "seconds"}
    assert "3 tried" in result.stdout


def test_a_single_start_reports_ipopt_iterations_as_progress():
    messages: list[str] = []
    problem = problem_from_text((ROOT / "problems" / "underwater_feasible.yaml").read_text())
    solution = api.solve(problem, progress=messages.append, cache=False)
    assert solution.solved
    iterations = [m for m in messages if "iteration" in m]
    assert iterations and "objective" in iterations[0] and "constraint violation" in iterations[0]


def test_starts_that_run_out_of_their_share_of_iterations(monkeypatch):
    """With several starts each runs a share of the iteration limit; when none is certified
    within it, the one closest to certified goes on, and the plan is the one found without
    the share (here the share is 3 iterations, so that every start runs out)."""
    # Cantelli's rows: under the default bound (four moments here) a start cut at three
    # iterations brings one more from the two-moment plan (riskplan.solve.loworder)
    problem = api.load_problem(ROOT / "tests" / "assets" / "homotopy" / "integrator_post.yaml").with_bound("cantelli")
    full = api.solve(problem, jobs=1)
    monkeypatch.setattr(planner, "START_ITERATIONS", 3)
    short = api.solve(problem, jobs=1)
    assert short.solved
    statuses = [s["solver_status"] for s in short.starts]
    assert statuses.count("Maximum_Iterations_Exceeded") == len(statuses) - 1  # one went on and converged
    kept = short.starts[short.start]
    assert kept["iterations"] > 3 and kept["certified"]
    assert short.objective == pytest.approx(full.objective, rel=1e-6)  # the same plan


def test_when_no_start_is_certified_within_its_share_more_than_one_goes_on():
    """The unfinished starts go on closest to certified first; where the first is still not
    certified the next goes on too, and no more than CONTINUED do."""
    from types import SimpleNamespace

    from riskplan.solve.ipopt import Attempt

    def outcome(index: int, worst: float) -> multistart.Outcome:
        cert = SimpleNamespace(certified=False, constraints=[SimpleNamespace(upper=[worst], risk=0.1)])
        attempt = Attempt(np.full((2, 1), float(index)), 1.0, "Maximum_Iterations_Exceeded", 30, 0.1)
        return multistart.Outcome(index, f"start {index}", attempt.controls, attempt, (1, 1), cert)

    outcomes = [outcome(0, 0.5), outcome(1, 0.2), outcome(2, 0.3), outcome(3, 0.4)]
    went_on: list[int] = []

    def go_on(controls: np.ndarray):
        went_on.append(int(controls[0, 0]))
        certified = len(went_on) == 2   # the second to go on converges
        return (Attempt(controls, 1.0, "Solve_Succeeded" if certified else "Maximum_Iterations_Exceeded", 50, 0.1),
                SimpleNamespace(certified=certified, constraints=[]))

    multistart.continue_unfinished(outcomes, go_on, "none certified", lambda _msg: None)
    assert went_on == [1, 2][: multistart.CONTINUED]   # closest to certified (0.2, then 0.3) first
    assert outcomes[2].certified == (multistart.CONTINUED >= 2)
    assert outcomes[2].attempt.iterations == 80        # both runs counted

    def never_converges(controls: np.ndarray):
        went_on.append(int(controls[0, 0]))
        return Attempt(controls, 1.0, "Maximum_Iterations_Exceeded", 50, 0.1), None

    went_on.clear()
    multistart.continue_unfinished(outcomes[:1] + [outcome(1, 0.2), outcome(2, 0.3), outcome(3, 0.4)],
                                   never_converges, "none certified", lambda _msg: None)
    assert len(went_on) == multistart.CONTINUED        # none converges: no more than CONTINUED go on


@pytest.mark.slow
def test_an_unfinished_start_that_goes_on_is_kept_when_certified(monkeypatch):
    """walker_drag (a moving obstacle at risk 0.001) with a share of 60 iterations: neither
    start is certified within it; a start that went on is certified and kept, and Monte
    Carlo confirms it. (With the usual share both are certified within it.)"""
    monkeypatch.setattr(planner, "START_ITERATIONS", 60)
    problem = api.load_problem(HOMOTOPY / "walker_drag.yaml")
    solution = api.solve(problem, jobs=1, cache=False)
    assert solution.solved, solution.message
    went_on = [s for s in solution.starts if s["iterations"] > planner.START_ITERATIONS]
    assert 1 <= len(went_on) <= multistart.CONTINUED
    assert solution.starts[solution.start] in went_on
    assert_confirmed(problem, solution.controls, samples=20_000)


@pytest.mark.slow
def test_an_unfinished_start_goes_on_as_it_went(monkeypatch):
    """In multiple shooting a start that fails in moments about the start is tried again in
    central moments; when no start is certified within its share, the one that goes on
    does the same with the rest. integrator_post in moments as variables (not in the means,
    as its dynamics would have it) with every start cut at four iterations: about the start
    neither start converges in the rest (998 iterations each), in central moments one does
    (unicycle_two_posts likewise: in 23 iterations)."""
    monkeypatch.setattr(MeanMultipleShooting, "applies", staticmethod(lambda system: False))
    monkeypatch.setattr(planner, "START_ITERATIONS", 4)
    problem = api.load_problem(HOMOTOPY / "integrator_post.yaml").with_bound("cantelli")
    solution = api.solve(problem, transcription="multiple", jobs=1, cache=False)
    assert solution.solved, solution.message
    kept = solution.starts[solution.start]
    assert kept["certified"] and kept["iterations"] > 4
    assert_confirmed(problem, solution.controls)
