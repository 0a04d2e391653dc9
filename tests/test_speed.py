"""The compile cache and the benchmark command (timings are measured by `make bench`, not
asserted here: timed tests flake on shared machines)."""

from __future__ import annotations

import json

import pytest
from conftest import ASSETS, PROBLEMS


def test_compile_cache_hit_miss_and_bypass(cli, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("RISKPLAN_CACHE_DIR", str(cache))
    out = tmp_path / "plan.json"
    problem = PROBLEMS / "ground_vehicle.yaml"
    assert cli("solve", problem, "-o", out, "-q").code == 0
    first = json.loads(out.read_text())
    assert first["compile_cache"] == "miss" and len(list(cache.glob("*.pkl"))) == 1
    assert cli("solve", problem, "-o", out, "-q").code == 0
    second = json.loads(out.read_text())
    assert second["compile_cache"] == "hit"
    assert second["objective"] == pytest.approx(first["objective"], rel=1e-9)
    assert cli("solve", problem, "-o", out, "-q", "--no-cache").code == 0
    assert json.loads(out.read_text())["compile_cache"] == "off"


def test_corrupt_cache_entry_is_rebuilt(cli, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv("RISKPLAN_CACHE_DIR", str(cache))
    out = tmp_path / "plan.json"
    problem = PROBLEMS / "ground_vehicle.yaml"
    assert cli("solve", problem, "-o", out, "-q").code == 0
    entry = next(cache.glob("*.pkl"))
    entry.write_bytes(b"not a pickle")
    assert cli("solve", problem, "-o", out, "-q").code == 0
    assert json.loads(out.read_text())["compile_cache"] == "miss"


def test_cache_key_depends_on_content_and_version(monkeypatch):
    import riskplan.compile.cache as cache

    a = cache.cache_key("abc")
    assert cache.cache_key("abd") != a
    monkeypatch.setattr(cache, "__version__", "99.0")
    assert cache.cache_key("abc") != a


def test_warm_run_does_not_import_sympy(tmp_path):
    import os
    import subprocess
    import sys

    from conftest import ROOT

    env = dict(os.environ, PYTHONPATH=str(ROOT), RISKPLAN_CACHE_DIR=str(tmp_path / "c"))
    args = [sys.executable, "-X", "importtime", "-m", "riskplan", "solve", str(PROBLEMS / "ground_vehicle.yaml"),
            "-o", str(tmp_path / "p.json"), "-q"]
    subprocess.run(args, env=env, check=True, capture_output=True)
    warm = subprocess.run(args, env=env, check=True, capture_output=True, text=True)
    assert "sympy" not in warm.stderr


@pytest.mark.slow
def test_bench_command(cli, tmp_path):
    out = tmp_path / "results.json"
    result = cli("bench", PROBLEMS / "ground_vehicle.yaml", "--repeat", "1", "-n", "2000", "--no-horizon",
                 "-o", out)
    assert result.code == 0, result.stderr
    data = json.loads(out.read_text())
    row = data["problems"][0]
    assert row["status"] == "solved" and row["verify"]["passed"]
    for key in ("cold", "warm"):
        runs = row["solve_process_s"][key]
        assert runs["min"] <= runs["median"] <= runs["max"]
    assert row["nlp"]["single"]["variables"] == 20
    assert row["nlp"]["multiple"]["hessian_nnz"] > 0
    assert row["speedup_vs_paper"]["cold"] == pytest.approx(row["paper_s"] / row["solve_process_s"]["cold"]["median"])
    assert "riskplan bench" in result.stdout


@pytest.mark.slow
def test_bench_solves_with_the_bound_and_order_asked(cli, tmp_path):
    """`bench --bound --order` times `solve --bound --order` (the NLP sizes too); one that solve
    would refuse is refused first, naming the file."""
    out = tmp_path / "results.json"
    path = ASSETS / "moments" / "point_bimodal.yaml"   # order auto takes 8 here
    result = cli("bench", path, "--bound", "moments", "--order", "4", "--repeat", "1", "-n", "2000",
                 "--no-horizon", "-o", out)
    assert result.code == 0, result.stderr
    data = json.loads(out.read_text())
    row = data["problems"][0]
    assert (data["bound"], data["order"]) == ("moments", 4)
    assert row["status"] == "solved" and row["verify"]["passed"]
    solved = cli("solve", path, "--bound", "moments", "--order", "4", "-o", tmp_path / "s.json", "-q")
    assert solved.code == 0
    solution = json.loads((tmp_path / "s.json").read_text())
    assert row["objective"] == pytest.approx(solution["objective"], rel=1e-9)
    assert row["nlp"]["moments"] == solution["nlp"]["moments"]
    assert "--bound moments --order 4" in result.stdout
    assert {v["order"] for v in solution["bound_check"].values()} == {4}
    refused = cli("bench", PROBLEMS / "ground_vehicle.yaml", "--order", "8", "--no-horizon", "-o", out)
    assert refused.code == 2 and "ground_vehicle.yaml" in refused.stderr and "--bound moments" in refused.stderr


def test_horizon_series_fits_an_exponent(tmp_path):
    from riskplan.bench import horizon_series

    series = horizon_series(PROBLEMS / "ground_vehicle.yaml", horizons=(10, 40), transcriptions=("auto", "single"))
    assert {r["steps"] for r in series["runs"]} == {10, 40}
    assert set(series["exponent"]) == {"auto", "single"}
    assert all(r["status"] == "solved" and r["exit"] == 0 for r in series["runs"])
    assert series["exponent"]["single"] is not None
    assert [r["coarse_start"] for r in series["runs"] if r["transcription"] == "auto"] == [False, True]


def test_a_speed_up_below_one_keeps_its_digits():
    """The table's "vs paper": whole from 10 up, two digits below (aerial at order 8, cold with
    its compile, 0.054 of the paper's speed, read "0x")."""
    from riskplan.bench import times

    assert [times(v) for v in (63.2, 9.96, 6.02, 0.054)] == ["63x", "10x", "6x", "0.054x"]
