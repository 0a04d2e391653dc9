"""Multiple shooting handed single shooting's plan (riskplan.solve.handover): where it
certifies no start, single shooting searches from the same starts and decides, and every
start of the three solves is reported."""

from __future__ import annotations

import importlib
import json
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import PROBLEMS, ROOT, assert_confirmed
from typer.testing import CliRunner

from riskplan import api
from riskplan.cli import app
from riskplan.solve.handover import PREFIX, hand_over
from riskplan.spec import load_problem
from riskplan.status import Status


def _result(status: Status, objective: float, labels: list[str], certified: list[bool], kept: int = 0,
            seconds: float = 1.0):
    starts = [{"index": i, "label": label, "objective": objective, "certified": ok, "solver_status": "x",
               "iterations": 10, "seconds": seconds} for i, (label, ok) in enumerate(zip(labels, certified))]
    return SimpleNamespace(status=status, objective=objective, controls=np.full((3, 1), objective), starts=starts,
                           start=kept, timings={"solve": seconds, "nlp_build": 0.5}, message="m")


def _runner(single):
    calls = []

    def run(**kw):
        calls.append(kw)
        return single
    return run, calls


def test_a_certified_multiple_shooting_result_is_kept_without_a_handover():
    first = _result(Status.SOLVED, 5.0, ["post left"], [True])
    run, calls = _runner(None)
    assert hand_over(first, run, lambda _m: None) == (first, None)
    assert calls == []


def test_single_shootings_plan_is_kept_where_multiple_shooting_certifies_no_start():
    first = _result(Status.SOLVER_FAILED, 9.0, ["post left", "post right"], [False, False], seconds=2.0)
    single = _result(Status.SOLVED, 7.0, ["post left", "post right"], [False, True], kept=1)
    run, calls = _runner(single)
    kept, handover = hand_over(first, run, lambda _m: None)
    assert kept is single and handover is not None and not handover.every_start
    assert calls == [{"transcription": "single"}]
    assert [s["label"] for s in kept.starts] == ["post left", "post right", PREFIX + "post left",
                                                 PREFIX + "post right"]
    assert [s["index"] for s in kept.starts] == [0, 1, 2, 3] and kept.start == 3
    assert kept.timings == {"solve": 3.0, "nlp_build": 1.0}
    assert handover.to_json()["status"] == "solved" and handover.to_json()["objective"] == 7.0
    assert "single shooting's plan" in kept.message


@pytest.mark.parametrize("status", [Status.INFEASIBLE, Status.SOLVER_FAILED])
def test_single_shootings_verdict_is_the_solves_where_it_certifies_no_plan(status):
    first = _result(Status.SOLVER_FAILED, 9.0, ["a"], [False])
    single = _result(status, float("nan"), ["a"], [False])
    run, _ = _runner(single)
    kept, handover = hand_over(first, run, lambda _m: None)
    assert kept is single and kept.status is status
    assert handover.to_json()["objective"] is None and "single shooting's verdict" in kept.message
    assert [s["label"] for s in kept.starts] == ["a", PREFIX + "a"] and kept.start == 1


def test_without_multiple_shootings_starts_single_shooting_decides_at_once():
    single = _result(Status.SOLVED, 7.0, ["a"], [True])
    run, calls = _runner(single)
    kept, handover = hand_over(None, run, lambda _m: None)
    assert kept is single and handover.every_start and len(calls) == 1
    assert [s["label"] for s in kept.starts] == ["a"] and kept.start == 0


def test_the_handover_runs_where_multiple_shooting_certifies_no_start(monkeypatch):
    """underwater_feasible, multiple shooting made to fail from its usual starts: the plan is
    single shooting's, and the JSON and the message say so."""
    solve_module = importlib.import_module("riskplan.solve")
    real = solve_module.solve

    def failing(system, transcription, **kw):
        result = real(system, transcription, **kw)
        if transcription == "multiple":
            result.status, result.starts = Status.SOLVER_FAILED, [dict(s, certified=False) for s in result.starts]
        return result

    monkeypatch.setattr(solve_module, "solve", failing)
    problem = load_problem(PROBLEMS / "underwater_feasible.yaml")
    reference = api.solve(problem, transcription="single")
    solution = api.solve(problem, transcription="multiple")
    doc = solution.run.document
    assert solution.status == Status.SOLVED and doc["nlp"]["transcription"] == "single"
    assert doc["handover"]["status"] == "solved" and doc["handover"]["every_start"]
    assert doc["starts"][doc["start"]]["label"].startswith(PREFIX)
    assert not doc["starts"][0]["label"].startswith(PREFIX) and not doc["starts"][0]["certified"]
    assert solution.objective == pytest.approx(reference.objective, rel=1e-9)
    assert "single shooting's plan" in solution.message


@pytest.mark.slow
def test_multiple_shooting_plans_the_unicycle_single_shooting_plans(tmp_path):
    """tests/assets/unicycle.yaml (unbounded controls, a plan that turns 3.4 rad in a step):
    multiple shooting converges from no start (it exited 4 after 236 s with 1000 iterations),
    single shooting plans it (395 iterations from one start, its 300 and 95 more; 189 before the
    heading noise's powers were kept in sines, 105-112 before the small trigonometric moments
    were summed as series: IPOPT's path here moves with the last digits): certified, exit 0,
    not refuted by Monte Carlo, the handover in the JSON."""
    path = ROOT / "tests" / "assets" / "unicycle.yaml"
    out = tmp_path / "s.json"
    result = CliRunner().invoke(app, ["solve", str(path), "--transcription", "multiple", "--max-iter", "500", "-o",
                                      str(out), "-q"])
    assert result.exit_code == 0, result.output
    doc = json.loads(out.read_text())
    single = api.solve(load_problem(path), transcription="single")
    assert doc["certified"] and doc["handover"]["status"] == "solved"
    assert doc["objective"] == pytest.approx(single.objective, rel=1e-4)
    controls = np.array([doc["controls"][c] for c in doc["controls"]]).T
    assert_confirmed(load_problem(path), controls)


def test_after_a_handover_the_solves_with_other_orders_are_single_shootings(monkeypatch):
    """At order 6, multiple shooting from the usual starts failing and a single-shooting start
    failing too: the order-4 problem goes to single shooting at once, and its plan, one more
    start at order 6, is solved in single shooting (in multiple shooting, from a plan, one
    took 783 s where single shooting's whole solve took 9 s). The planner is a stand-in that
    records how it was called."""
    from riskplan import pipeline
    from riskplan.options import SolveOptions
    from riskplan.solve.search import initial_guess

    calls = []
    solve_module = importlib.import_module("riskplan.solve")

    def planner(system, transcription, guess=None, label="", going_on=True, **kw):
        order = max(c.order for c in system.constraints)
        calls.append((order, transcription, guess is not None, going_on))
        certified = transcription == "single" and (order == 4 or guess is not None)
        status = Status.SOLVED if transcription == "single" else Status.SOLVER_FAILED
        result = _result(status, 10.0 if guess is None else 9.0, [label or "post left", "post right"],
                         [certified, certified or guess is not None])
        result.controls = initial_guess(system)
        result.solver_status, result.handover = "Solve_Succeeded", None
        return result

    monkeypatch.setattr(solve_module, "solve", planner)
    problem = load_problem(ROOT / "tests" / "assets" / "moments" / "moving_bimodal.yaml")
    options = SolveOptions(transcription="multiple", order=6)
    problem = pipeline.with_options(problem, options)
    system, _ = pipeline._compiled(problem, options, use_cache=True)
    result, _, low = pipeline._solved(problem, system, options, True, None)
    assert calls[0] == (6, "multiple", False, False)      # multiple shooting's usual starts, none going on
    assert calls[1] == (6, "single", False, True)         # the handover
    assert calls[2] == (4, "single", False, True)         # the order-4 problem: single shooting at once
    assert calls[3] == (6, "single", True, True)          # its plan, one more start at order 6
    assert len(calls) == 4 and low is not None and low.used and result.handover is not None


WALL = """\
name: wall-1d
horizon: {steps: 8, dt: 0.25}
states: [x]
controls:
  u: {low: -2, high: 2}
noise:
  w: {dist: uniform, low: -0.1, high: 0.1}
dynamics:
  x: x + dt*(u + w)
initial:
  x: {dist: normal, mean: 0, std: 0.02}
parameters:
  c: {dist: uniform, low: -0.02, high: 0.02}
risk: 0.05
bound: cantelli
obstacles:
  - name: wall
    p: (x - 1 - c)**2 - 0.2**2
goal: {p: (x - 2)**2 - 0.2**2, risk: 0.1}
cost: {stage: u**2}
"""


def test_multiple_shooting_says_no_plan_is_found_through_single_shooting(cli, tmp_path):
    """A point on a line whose goal lies past a wall: no plan exists. Multiple shooting's
    start is not certified; single shooting's verdict is the solve's: exit 3, the wall named,
    every start listed, the handover in the JSON."""
    path, out = tmp_path / "wall.yaml", tmp_path / "s.json"
    path.write_text(WALL)
    result = cli("solve", path, "--transcription", "multiple", "-o", out, "-q")
    assert result.code == 3, result.stderr
    doc = json.loads(out.read_text())
    assert doc["status"] == "infeasible" and doc["handover"]["status"] == "infeasible"
    assert "wall at step(s)" in doc["message"] and "single shooting's verdict" in doc["message"]
    labels = [s["label"] for s in doc["starts"]]
    assert not labels[0].startswith(PREFIX) and labels[-1].startswith(PREFIX)
