"""mission_risk: Prob(any obstacle hit at any step) <= Delta through Boole's inequality over
per-step risks the optimizer allocates; certified on the sum of the certified per-step
bounds, and judged by verify on the measured trajectory risk."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import PROBLEMS, roughen_certification

from riskplan import api
from riskplan.verify.binomial import clopper_pearson

FILE = (PROBLEMS / "underwater_feasible.yaml").read_text()


def _mission(risk: float, per_step: str | None = None) -> str:
    text = FILE.replace("risk: 0.1                     # per obstacle and step",
                        f"mission_risk: {risk}" + (f"\nrisk: {per_step}" if per_step else ""))
    assert "mission_risk" in text
    return text


@pytest.mark.parametrize("transcription", ["single", "multiple"])
def test_a_mission_plan_is_certified_on_the_sum_and_confirmed(transcription):
    problem = api.parse_problem(_mission(0.3))
    solution = api.solve(problem, transcription=transcription, cache=False)
    assert solution.solved, solution.message
    per_step = solution.risk_bounds["obstacles"]
    total = sum(sum(v) for v in per_step.values())
    assert solution.risk_bounds["mission"] == pytest.approx(total, rel=1e-9)
    assert total <= 0.3
    assert solution.bound_check["mission"]["certified"] is True
    # the optimizer spends the budget where it is needed: not an even share
    values = np.concatenate([np.asarray(v) for v in per_step.values()])
    assert values.max() > 3 * 0.3 / values.size
    report = api.verify(problem, solution, samples=50_000, seed=5)
    assert report.passed, report.document["failures"]
    hits = report.document["trajectory_risk"]["hits"]
    assert clopper_pearson(hits, 50_000)[0] <= 0.3


def test_the_mission_is_cheaper_to_meet_the_larger_it_is_and_capped_per_step():
    loose = api.solve(api.parse_problem(_mission(0.3)), cache=False)
    tight = api.solve(api.parse_problem(_mission(0.2)), cache=False)
    assert loose.solved and tight.solved
    assert loose.objective < tight.objective
    # a per-step cap below the largest step's share of the loose plan binds
    cap = round(0.8 * max(max(v) for v in loose.risk_bounds["obstacles"].values()), 4)
    capped = api.solve(api.parse_problem(_mission(0.3, per_step=str(cap))), cache=False)
    assert capped.solved, capped.message
    assert max(max(v) for v in capped.risk_bounds["obstacles"].values()) <= cap
    assert capped.objective > loose.objective


def test_an_unreachable_mission_is_exit_3_naming_it(cli, tmp_path):
    path = tmp_path / "mission.yaml"
    path.write_text(_mission(0.02))
    result = cli("solve", path, "-o", tmp_path / "plan.json", "--no-cache")
    assert result.code == 3, result.stderr
    assert "mission (any obstacle, any step)" in result.stderr + result.stdout


def test_verify_judges_the_trajectory_risk_against_the_mission(cli, tmp_path):
    plan = tmp_path / "plan.json"
    assert cli("solve", PROBLEMS / "underwater_feasible.yaml", "-o", plan).code == 0
    strict = tmp_path / "mission.yaml"
    strict.write_text(_mission(0.001, per_step="0.1"))
    result = cli("verify", strict, plan, "-n", "50000", "--json")
    report = json.loads(result.stdout)
    assert result.code == 1
    assert any(f.startswith("mission (any obstacle, any step)") for f in report["failures"])
    assert report["trajectory_risk"]["risk"] == 0.001


def test_the_bound_option_overrides_the_file_like_an_edited_file(cli, tmp_path):
    edited = tmp_path / "cantelli.yaml"
    edited.write_text(FILE.replace("\nbound: vp", "\nbound: cantelli"))
    assert "bound: cantelli" in edited.read_text()
    assert cli("solve", edited, "-o", tmp_path / "a.json").code == 0
    result = cli("solve", PROBLEMS / "underwater_feasible.yaml", "--bound", "cantelli", "-o", tmp_path / "b.json")
    assert result.code == 0, result.stderr
    a, b = (json.loads((tmp_path / n).read_text()) for n in ("a.json", "b.json"))
    assert b["bound"] == "cantelli" and b["objective"] == pytest.approx(a["objective"], rel=1e-9)
    for name in a["risk_bounds"]["obstacles"]:
        assert np.allclose(a["risk_bounds"]["obstacles"][name], b["risk_bounds"]["obstacles"][name], rtol=1e-9)
    wrong = cli("solve", PROBLEMS / "underwater_feasible.yaml", "--bound", "chebyshev")
    assert wrong.code == 2 and "bounds: vp, cantelli" in wrong.stderr


def test_a_mission_that_misses_by_the_certification_error_is_solved_again_below_it(monkeypatch):
    """Error estimates far above the NLP's margin: the sum of the per-step bounds misses the
    mission risk by them, and the plan is solved once more aiming below them."""
    roughen_certification(monkeypatch, 1e-5)
    solution = api.solve(api.parse_problem(_mission(0.3)), cache=False)
    assert solution.solved, solution.message
    assert solution.bound_check["mission"]["certified"] and solution.risk_bounds["mission"] <= 0.3
