"""The Monte Carlo on Dask (``--scheduler``): the same counts as on one machine, whatever
the number of workers. Dask runs in child processes here, so that its threads never stay
in the test process (where they would stop the simulation from forking)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from conftest import PROBLEMS, ROOT

pytest.importorskip("distributed")

SAME_COUNTS = """
import json, sys
import numpy as np
import riskplan
from riskplan.verify.distributed import open_scheduler
from riskplan.verify.montecarlo import simulate

if __name__ == "__main__":
    problem = riskplan.load_problem(sys.argv[1])
    controls = np.array(json.loads(sys.argv[2]))
    out = {}
    counts, _ = simulate(problem, controls, 150_000, seed=7)
    out["here"] = [counts.obstacle_hits[o.name].tolist() for o in problem.obstacles] + [counts.goal_reached,
                                                                                       counts.trajectory_hits]
    for workers in (1, 2):
        with open_scheduler("local", workers) as cluster:
            assert cluster.workers == workers
            counts, _ = simulate(problem, controls, 150_000, seed=7, scheduler=cluster)
        out[workers] = [counts.obstacle_hits[o.name].tolist() for o in problem.obstacles] + [counts.goal_reached,
                                                                                            counts.trajectory_hits]
    print(json.dumps(out))
"""


def _python(code: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, cwd=ROOT,
                          timeout=300)


def _riskplan(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "riskplan", *map(str, args)], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)


@pytest.fixture(scope="module")
def plan(tmp_path_factory):
    path = tmp_path_factory.mktemp("dask") / "plan.json"
    r = _riskplan("solve", PROBLEMS / "underwater_feasible.yaml", "-o", path, "-q")
    assert r.returncode == 0, r.stderr
    return path


def test_one_and_two_workers_give_the_counts_of_one_machine(plan, tmp_path):
    controls = json.loads(plan.read_text())["controls"]
    script = tmp_path / "same.py"  # spawned Dask workers re-import the main module: a file, not -c
    script.write_text(SAME_COUNTS)
    r = subprocess.run([sys.executable, str(script), str(PROBLEMS / "underwater_feasible.yaml"),
                        json.dumps([list(v) for v in zip(*controls.values())])],
                       capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["1"] == out["here"] and out["2"] == out["here"]
    assert out["here"][0][1] > 0  # the blob is hit: the comparison is not of zeros


def test_cli_verify_on_a_local_cluster(plan):
    here = _riskplan("verify", PROBLEMS / "underwater_feasible.yaml", plan, "-n", "1.5e5", "--json", "-q")
    there = _riskplan("verify", PROBLEMS / "underwater_feasible.yaml", plan, "-n", "1.5e5", "--json", "-q",
                      "--scheduler", "local")
    assert here.returncode == 0 and there.returncode == 0, there.stderr[-2000:]
    a, b = json.loads(here.stdout), json.loads(there.stdout)
    assert a["obstacles"] == b["obstacles"] and a["goal"] == b["goal"]


def test_cli_sweep_on_a_local_cluster(tmp_path):
    args = ["sweep", PROBLEMS / "underwater_feasible.yaml", "--set", "goal.risk=0.1,0.2", "-n", "40000", "-o", "-",
            "-q"]
    here = _riskplan(*args)
    there = _riskplan(*args, "--scheduler", "local")
    assert here.returncode == 0 and there.returncode == 0, there.stderr[-2000:]
    assert here.stdout.splitlines()[0] == there.stdout.splitlines()[0]
    column = here.stdout.splitlines()[0].split(",").index("goal_miss_measured")
    for a, b in zip(here.stdout.splitlines()[1:], there.stdout.splitlines()[1:]):
        assert a.split(",")[column] == b.split(",")[column] != ""


@pytest.mark.parametrize("address", ["tcp://", "http://host:8786", "tcp://host:port", "remote"])
def test_bad_addresses_are_exit_2(cli, plan, address):
    r = cli("verify", PROBLEMS / "underwater_feasible.yaml", plan, "-n", "1000", "--scheduler", address)
    assert r.code == 2 and "--scheduler" in r.stderr


def test_unreachable_scheduler_is_exit_2(plan):
    r = _riskplan("verify", PROBLEMS / "underwater_feasible.yaml", plan, "-n", "1000", "--scheduler",
                  "tcp://127.0.0.1:9")
    assert r.returncode == 2 and "could not reach the Dask scheduler" in r.stderr


def test_without_dask_the_option_says_how_to_install_it(plan):
    code = ("import sys; sys.modules['dask'] = None; sys.modules['dask.distributed'] = None\n"
            "from riskplan.cli import main\nmain(sys.argv[1:])")
    r = _python(code, "verify", str(PROBLEMS / "underwater_feasible.yaml"), str(plan), "-n", "1000",
                "--scheduler", "local")
    assert r.returncode == 2 and "pip install 'riskplan[dask]'" in r.stderr
