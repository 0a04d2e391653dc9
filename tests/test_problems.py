"""Every shipped problem file: solved and verified (small sample counts), or drawn."""

from __future__ import annotations

import json

import pytest
from conftest import PROBLEMS

pytestmark = pytest.mark.slow

PLANNING = {
    # file: expected solve exit code
    "underwater.yaml": 3,
    "underwater_feasible.yaml": 0,
    "aerial.yaml": 0,
    "ground_vehicle.yaml": 0,
}
CONTOURS = {"contour_example2.yaml"}


def test_every_shipped_problem_is_covered():
    assert {p.name for p in PROBLEMS.glob("*.yaml")} == set(PLANNING) | CONTOURS


@pytest.mark.parametrize("name", ["aerial.yaml", "ground_vehicle.yaml", "underwater_feasible.yaml"])
def test_solve_verify_and_plot(cli, tmp_path, name):
    solution = tmp_path / "plan.json"
    result = cli("solve", PROBLEMS / name, "-o", solution, "--quiet")
    assert result.code == PLANNING[name], result.stderr
    doc = json.loads(solution.read_text())
    assert doc["status"] == "solved"
    report = tmp_path / "report.json"
    result = cli("verify", PROBLEMS / name, solution, "--samples", "20000", "--seed", "1", "-o", report, "--quiet")
    assert result.code == 0, result.stderr
    data = json.loads(report.read_text())
    for ob in data["obstacles"].values():
        assert ob["max_measured"] <= ob["risk"]
    assert data["goal"]["reach"] >= 0.9
    image = tmp_path / "plan.png"
    result = cli("plot", PROBLEMS / name, solution, "-o", image, "--samples", "500")
    assert result.code == 0, result.stderr
    assert image.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and image.stat().st_size > 20_000


def test_aerial_plan_must_avoid_the_balls_on_the_straight_line(cli, tmp_path):
    """The file's comment promises that two balls block the straight path: at least two
    ball constraints are active (bound at the risk level) in the optimal plan."""
    solution = tmp_path / "aerial.json"
    assert cli("solve", PROBLEMS / "aerial.yaml", "-o", solution, "--quiet").code == 0
    doc = json.loads(solution.read_text())
    active = [n for n, v in doc["risk_bounds"]["obstacles"].items() if max(v) > 0.099]
    assert {"ball1", "ball2"} <= set(active)


def test_contour_command(cli, tmp_path):
    image = tmp_path / "contour.png"
    result = cli("contour", PROBLEMS / "contour_example2.yaml", "--risk", "0.05,0.1,0.2", "-o", image,
                 "--resolution", "80")
    assert result.code == 0, result.stderr
    assert image.read_bytes()[:4] == b"\x89PNG"
    assert "certified" in result.stdout
    assert cli("contour", PROBLEMS / "contour_example2.yaml", "--risk", "1.5").code == 2
    assert cli("contour", PROBLEMS / "contour_example2.yaml", "--xlim", "1").code == 2


def test_contour_file_cannot_be_solved(cli, tmp_path):
    result = cli("solve", PROBLEMS / "contour_example2.yaml", "-o", tmp_path / "x.json")
    assert result.code == 2 and "describes no planning problem" in result.stderr
