"""riskplan sweep: a grid of settings, each plan solved and verified, one CSV row each; the
rows do not depend on the number of processes."""

from __future__ import annotations

import csv
import io

from conftest import PROBLEMS

from riskplan import sweep
from riskplan.spec.loader import load_file
from riskplan.spec.problem import from_document

FILE = PROBLEMS / "underwater_feasible.yaml"


def _rows(text: str) -> list[dict[str, str]]:
    return list(csv.DictReader(io.StringIO(text)))


def test_a_grid_in_order_with_its_verified_risks(cli, tmp_path):
    out = tmp_path / "sweep.csv"
    png = tmp_path / "sweep.png"
    result = cli("sweep", FILE, "--set", "risk=0.05,0.2", "--set", "bound=vp,cantelli", "-o", out, "--plot", png,
                 "-n", "20000", "--jobs", "2")
    assert result.code == 0, result.stderr
    rows = _rows(out.read_text())
    assert [(r["risk"], r["bound"]) for r in rows] == [("0.05", "vp"), ("0.05", "cantelli"), ("0.2", "vp"),
                                                       ("0.2", "cantelli")]
    assert all(r["status"] == "solved" for r in rows)
    assert all(float(r["worst_bound"]) <= float(r["risk"]) + 1e-12 for r in rows)
    assert all(float(r["worst_measured"]) <= float(r["risk"]) for r in rows)
    costs = {(r["risk"], r["bound"]): float(r["cost"]) for r in rows}
    assert costs[("0.05", "cantelli")] > costs[("0.2", "cantelli")]   # the price of safety
    assert png.exists()


def test_rows_do_not_depend_on_the_number_of_processes():
    one = sweep.run(FILE, ["goal.risk=0.1,0.2"], 5000, 3, 1, lambda _m: None)[1]
    two = sweep.run(FILE, ["goal.risk=0.1,0.2"], 5000, 3, 2, lambda _m: None)[1]
    assert [{k: v for k, v in r.items() if k != "solve_s"} for r in one] == \
        [{k: v for k, v in r.items() if k != "solve_s"} for r in two]


def test_unknown_keys_and_values_are_exit_2_with_the_list(cli):
    result = cli("sweep", FILE, "--set", "obstacles.rock.risk=0.1")
    assert result.code == 2 and "obstacles.blob.risk" in result.stderr and "horizon.steps" in result.stderr
    assert cli("sweep", FILE, "--set", "risk=low").code == 2
    assert cli("sweep", FILE, "--set", "bound=chebyshev").code == 2


def test_a_point_keeps_the_total_time_and_names_itself():
    doc = load_file(FILE)
    point = sweep.point_document(doc, {"horizon.steps": 20, "obstacles.blob.risk": 0.05})
    problem = from_document(point)
    assert problem.steps == 20 and abs(problem.steps * problem.dt - 1.0) < 1e-12
    assert next(o for o in problem.obstacles if o.name == "blob").risk == 0.05
    assert "horizon.steps=20" in problem.file and problem.sha256 != doc.sha256
