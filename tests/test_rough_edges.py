"""Inputs built to break riskplan, and the pipes and files of shell scripts: each ends with
a clear answer (exit 2 naming where, in a few lines) or a documented success."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys

import pytest
from conftest import ASSETS, PROBLEMS, ROOT

SMALL = (
    "name: small\nhorizon: {steps: 5, dt: 0.1}\nstates: [x]\ncontrols: {u: {low: -1, high: 1}}\n"
    "dynamics: {x: x + dt*u}\ninitial: {x: {dist: normal, mean: 0, std: 0.1}}\nrisk: 0.1\n"
    "obstacles:\n  - {name: wall, p: 2 - x}\n"
)


def _env():
    return dict(os.environ, PYTHONPATH=str(ROOT))


def _riskplan(*args, stdin=None, shell_tail=None, cwd=None):
    """The command in a subprocess (for pipes and signals)."""
    command = [sys.executable, "-m", "riskplan", *[str(a) for a in args]]
    return subprocess.run(command, input=stdin, capture_output=True, env=_env(), cwd=cwd, timeout=120)


# --- hostile files -------------------------------------------------------------------------


@pytest.mark.parametrize("edit, where", [
    (("steps: 5", "steps: true"), "horizon.steps"),
    (("steps: 5", "steps: 10.5"), "horizon.steps"),
    (("dt: 0.1", "dt: true"), "horizon.dt"),
    (("std: 0.1", "std: false"), "initial.x.std"),
    (("low: -1", "low: true"), "controls.u.low"),
    (("risk: 0.1", "risk: true"), "risk"),
    (("risk: 0.1", "risk: .nan"), "risk"),
    (("std: 0.1", "std: .inf"), "initial.x.std"),
    (("high: 1}", "high: 1, guess: true}"), "controls.u.guess"),
    (("high: 1}", "high: 1, guess: [0, 0, false, 0, 0]}"), "controls.u.guess"),
    (("p: 2 - x}", "p: 2 - x, risk: false}"), "obstacles[0].risk"),
    (("risk: 0.1\n", "risk: 0.1\nparameters: {c: {dist: uniform, low: true, high: 1}}\n"), "parameters.c.low"),
    (("risk: 0.1\n", "risk: 0.1\nnoise: {w: {dist: laplace, loc: 0, scale: .nan}}\n"), "noise.w.scale"),
    (("risk: 0.1\n", "risk: 0.1\ngoal: {p: x - 1, risk: true}\n"), "goal.risk"),
])
def test_booleans_and_non_numbers_in_numeric_fields_are_exit_2(cli, tmp_path, edit, where):
    path = tmp_path / "bad.yaml"
    path.write_text(SMALL.replace(*edit))
    result = cli("check", path)
    assert result.code == 2, result.stdout
    assert where in result.stderr and "Traceback" not in result.stderr


def test_contour_reads_a_planning_problem_too(cli, tmp_path):
    """Contour needs only states, parameters and obstacles: the rest of the file must not matter."""
    result = cli("contour", PROBLEMS / "underwater_feasible.yaml", "-o", tmp_path / "c.png", "--resolution", "40",
                 "--risk", "0.1")
    assert result.code == 0, result.stderr
    assert (tmp_path / "c.png").exists()


def test_a_percentage_gets_a_number_to_write_instead(cli, tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(SMALL.replace("risk: 0.1", "risk: 1%"))
    result = cli("check", path)
    assert result.code == 2 and "(0.01)" in result.stderr


def _bomb(levels: int) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    return "\n".join(lines) + f"\nname: bomb\nstates: [x]\nbomb: *a{levels - 1}\n"


@pytest.mark.parametrize("name, content", [
    ("alias bomb", _bomb(9).encode()),                                 # 10^9 nodes expanded
    ("deep nesting", ("a: " + "[" * 500 + "]" * 500 + "\n").encode()),
    ("python tag", b"name: !!python/object/apply:os.system ['true']\n"),
    ("binary", bytes(range(256)) * 8),
    ("utf-16", SMALL.encode("utf-16")),
    ("huge power", SMALL.replace("x + dt*u", "x**99999 + dt*u").encode()),
    ("huge horizon", SMALL.replace("steps: 5", "steps: 100000000").encode()),
    ("empty", b""),
])
def test_hostile_files_are_exit_2_in_a_few_lines(cli, tmp_path, name, content):
    path = tmp_path / "hostile.yaml"
    path.write_bytes(content)
    result = cli("check", path)
    assert result.code == 2, (name, result.stdout[-500:])
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) <= 12


# --- output files --------------------------------------------------------------------------


def test_output_onto_a_directory_is_exit_2_naming_it(cli, tmp_path):
    problem = tmp_path / "small.yaml"
    problem.write_text(SMALL)
    result = cli("solve", problem, "-o", tmp_path)
    assert result.code == 2 and str(tmp_path) in result.stderr and "directory" in result.stderr


def test_a_path_through_a_file_is_exit_2_naming_the_file(cli, tmp_path):
    """`-o plan/out.json` where plan is a file, and a solution read from under a file: the
    answer names the file that is in the way (not 'File exists', not an internal error)."""
    problem = tmp_path / "small.yaml"
    problem.write_text(SMALL)
    blocker = tmp_path / "plan"
    blocker.write_text("{}")
    result = cli("solve", problem, "-o", blocker / "out.json")
    assert result.code == 2, result.stderr
    assert f"{blocker} is a file, not a folder" in result.stderr
    result = cli("verify", problem, blocker / "out.json", "-n", "10")
    assert result.code == 2, result.stderr
    assert "Traceback" not in result.stderr and "internal error" not in result.stderr
    assert str(blocker / "out.json") in result.stderr


def test_outputs_follow_the_umask(cli, tmp_path):
    problem = tmp_path / "small.yaml"
    problem.write_text(SMALL)
    old = os.umask(0o022)
    try:
        result = cli("solve", problem, "-o", tmp_path / "plan.json", "--csv", tmp_path / "plan.csv")
    finally:
        os.umask(old)
    assert result.code == 0, result.stderr
    for name in ("plan.json", "plan.csv"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o644


def test_the_csv_of_a_plan_that_is_not_solved_is_written_with_its_status(cli, tmp_path):
    csv = tmp_path / "plan.csv"
    result = cli("solve", PROBLEMS / "underwater.yaml", "-o", tmp_path / "plan.json", "--csv", csv)
    assert result.code == 3
    lines = csv.read_text().splitlines()
    assert lines[0].split(",")[0] == "k" and lines[0].split(",")[-1] == "status"
    assert all(line.split(",")[-1] == "infeasible" for line in lines[1:]) and len(lines) == 1 + 11


# --- pipes ---------------------------------------------------------------------------------


def test_verify_reads_the_solution_from_stdin(tmp_path):
    solved = _riskplan("solve", PROBLEMS / "underwater_feasible.yaml", "-o", "-", cwd=tmp_path)
    assert solved.returncode == 0, solved.stderr
    report = _riskplan("verify", PROBLEMS / "underwater_feasible.yaml", "-", "--json", "-n", "20000",
                       stdin=solved.stdout, cwd=tmp_path)
    assert report.returncode == 0, report.stderr
    assert json.loads(report.stdout)["passed"] is True


def test_csv_to_stdout_and_not_both_documents(cli, tmp_path):
    problem = tmp_path / "small.yaml"
    problem.write_text(SMALL)
    result = cli("solve", problem, "-o", tmp_path / "plan.json", "--csv", "-")
    assert result.code == 0, result.stderr
    assert result.stdout.startswith("k,t,u,x_mean,x_std,risk_wall\n")
    assert not (tmp_path / "-").exists()
    both = cli("solve", problem, "-o", "-", "--csv", "-")
    assert both.code == 2 and "two documents" in both.stderr


@pytest.mark.parametrize("tail", ["true", "head -1"])
def test_a_closed_pipe_ends_quietly(tmp_path, tail):
    command = (f"{sys.executable} -m riskplan solve {PROBLEMS / 'underwater_feasible.yaml'} -o "
               f"{'-' if 'head' in tail else tmp_path / 'plan.json'} | {tail}; echo \"rc=${{PIPESTATUS[0]}}\" >&2")
    done = subprocess.run(["bash", "-c", command], capture_output=True, text=True, env=_env(), cwd=tmp_path,
                          timeout=120)
    assert "Traceback" not in done.stderr
    code = int(done.stderr.strip().splitlines()[-1].split("=")[1])
    assert code in (0, 141), done.stderr


# --- check's advice ------------------------------------------------------------------------


def test_check_warns_of_a_flipped_obstacle_and_a_guess_outside_its_bounds(cli, tmp_path):
    text = (ASSETS / "homotopy" / "unicycle_ellipse.yaml").read_text()
    flipped = text.replace("p: (x - 1 - cx)**2/0.3**2 + (y - cy)**2/0.2**2 - 1",
                           "p: 1 - (x - 1 - cx)**2/0.3**2 - (y - cy)**2/0.2**2").replace("guess: 0.7", "guess: 2.5")
    assert flipped != text
    path = tmp_path / "flipped.yaml"
    path.write_text(flipped)
    result = cli("check", path)
    assert result.code == 0
    assert "obstacle 'ellipse' holds the initial mean" in result.stderr and "flip its sign" in result.stderr
    message = " ".join(result.stderr.split())  # the console wraps long lines
    assert "controls.v.guess" in message and "outside its bounds [0, 2]" in message
    clean = tmp_path / "clean.yaml"
    clean.write_text(text)
    assert "warning" not in cli("check", clean).stderr


def test_check_prints_the_basis_with_verbose(cli, tmp_path):
    problem = tmp_path / "small.yaml"
    problem.write_text(SMALL)
    assert "moments carried: E[1], E[x], E[x^2]" in cli("check", problem, "--verbose").stdout
    assert "E[x^2]" not in cli("check", problem).stdout


def test_variance_is_answered_with_std(cli, tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(SMALL.replace("std: 0.1", "variance: 0.01"))
    result = cli("check", path)
    assert result.code == 2 and "unknown key 'variance'" in result.stderr and "did you mean 'std'?" in result.stderr


def test_verify_table_names_the_binding_step_and_steps_without_hits(cli, tmp_path):
    plan = tmp_path / "plan.json"
    assert cli("solve", PROBLEMS / "underwater_feasible.yaml", "-o", plan).code == 0
    doc = json.loads(plan.read_text())
    blob = doc["risk_bounds"]["obstacles"]["blob"]
    binding = max(range(len(blob)), key=lambda i: blob[i]) + 1
    result = cli("verify", PROBLEMS / "underwater_feasible.yaml", plan, "-n", "20000")
    assert result.code == 0, result.stderr
    row = next(line for line in result.stdout.splitlines() if "blob" in line)
    assert f"{max(blob):.4f} (k={binding})" in row
    assert any("none hit" in line for line in result.stdout.splitlines() if "disk" in line)


def test_bench_and_plot_defaults_do_not_overwrite_tracked_files(cli, monkeypatch, tmp_path):
    import importlib

    bench = importlib.import_module("riskplan.bench")
    seen = {}

    def fake_run(problems, repeat, samples, output, series, say, bound=None, order=None):
        seen["output"] = output
        return {"problems": [], "horizon": None}

    monkeypatch.setattr(bench, "run", fake_run)
    monkeypatch.setattr(bench, "table", lambda data: "", raising=False)
    monkeypatch.chdir(tmp_path)
    cli("bench", "--no-horizon", PROBLEMS / "underwater_feasible.yaml")
    assert str(seen["output"]).startswith("riskplan-bench-") and str(seen["output"]).endswith(".json")
    plan = tmp_path / "plan.json"
    assert cli("solve", PROBLEMS / "underwater_feasible.yaml", "-o", plan).code == 0
    result = cli("plot", PROBLEMS / "underwater_feasible.yaml", plan, "-n", "50")
    assert result.code == 0, result.stderr
    assert (tmp_path / "underwater_feasible.png").exists()


def test_a_failing_value_is_printed_with_the_digits_that_tell_it_from_the_threshold():
    from riskplan.numbers import digits

    assert digits(0.050008, 0.05) == "0.05001" and digits(0.0500001, 0.05) == "0.0500001"
    assert digits(0.0500, 0.05) == "0.0500" and digits(0.0999999, 0.1) == "0.1000"
    assert digits(0.0213, 0.05) == "0.0213"
    assert float(digits(0.1 + 1e-12, 0.1)) != 0.1


def test_a_horizon_too_large_for_memory_is_exit_2_with_the_estimate(cli, monkeypatch, tmp_path):
    import importlib

    planner = importlib.import_module("riskplan.solve.planner")
    monkeypatch.setattr(planner, "available_memory", lambda: 64 * 2**20)   # a machine with 64 MiB free
    path = tmp_path / "long.yaml"
    path.write_text((PROBLEMS / "underwater_feasible.yaml").read_text().replace(
        "horizon: {steps: 10, dt: 0.1}", "horizon: {steps: 400, dt: 0.0025}"))
    result = cli("solve", path, "-o", tmp_path / "plan.json")
    assert result.code == 2, result.stderr
    assert "horizon.steps" in result.stderr and "GiB" in result.stderr and "T = 400" in result.stderr
    assert not (tmp_path / "plan.json").exists()
    # the same horizon where the memory is there is not refused by the estimate
    from riskplan.compile import compile_problem
    from riskplan.nlp.memory import memory_estimate
    from riskplan.spec import load_problem

    assert memory_estimate(compile_problem(load_problem(path)), "single") < 4 * 2**30


def test_verify_reports_tightness_and_never_calls_an_unresolved_one_met(cli, tmp_path):
    plan = tmp_path / "plan.json"
    assert cli("solve", PROBLEMS / "underwater_feasible.yaml", "-o", plan).code == 0
    result = cli("verify", PROBLEMS / "underwater_feasible.yaml", plan, "-n", "100000", "--json")
    report = json.loads(result.stdout)
    goal = report["goal"]["tightness"]
    assert goal["resolved"] and goal["hits"] >= 100
    assert goal["ratio"] == pytest.approx(goal["bound"] / goal["measured"])
    assert goal["interval"][0] <= goal["ratio"] <= goal["interval"][1]
    disk3 = report["obstacles"]["disk3"]["tightness"]
    assert not disk3["resolved"] and disk3["ratio"] is None and disk3["samples_needed"] > 100_000
    summary = report["tightness"]
    assert "disk3" in summary["unresolved"] and summary["worst"]["constraint"] in ("goal", "blob")
    assert "tightness (bound / measured at the binding step)" in result.stderr
    assert "disk3 (more than" in result.stderr


def test_sample_counts_in_scientific_notation(cli, tmp_path):
    plan = tmp_path / "plan.json"
    assert cli("solve", PROBLEMS / "underwater_feasible.yaml", "-o", plan).code == 0
    result = cli("verify", PROBLEMS / "underwater_feasible.yaml", plan, "-n", "2e4", "--json")
    assert result.code == 0, result.stderr
    assert json.loads(result.stdout)["samples"] == 20_000
    for bad in ("2.5", "0", "many"):
        assert cli("verify", PROBLEMS / "underwater_feasible.yaml", plan, "-n", bad).code == 2


# --- the Python API's arguments --------------------------------------------------------------


@pytest.mark.parametrize("kwargs, message", [
    ({"samples": 0}, "samples must be a whole number >= 1"),
    ({"samples": 2.5}, "samples must be a whole number >= 1"),
    ({"samples": True}, "samples must be a whole number >= 1"),
    ({"seed": -1}, "seed must be a whole number >= 0"),
])
def test_verify_arguments_are_input_errors(kwargs, message):
    import riskplan
    from riskplan.errors import InputError

    problem = riskplan.parse_problem(SMALL)
    with pytest.raises(InputError, match=message):
        riskplan.verify(problem, [[0.0]] * 5, **kwargs)


@pytest.mark.parametrize("controls", [[[0.1]] * 3, [[0.1, 0.2]] * 5, [0.1] * 4, [["a"]] * 5])
def test_a_control_array_of_the_wrong_shape_is_an_input_error(controls):
    """A notebook passes an array: one of the wrong shape is named with the shape needed,
    not a reshape error."""
    import riskplan
    from riskplan.errors import InputError

    problem = riskplan.parse_problem(SMALL)
    with pytest.raises(InputError, match=r"\(5, 1\)"):
        riskplan.verify(problem, controls, samples=10)
    report = riskplan.verify(problem, [0.1] * 5, samples=10)   # T numbers for one control: accepted
    assert report.to_json()


def test_a_heading_whose_noise_is_scaled_by_a_control_names_the_increment(cli, tmp_path):
    """theta + dt*omega*w inside cos(theta): the answer names theta's increment and the
    product, at theta's line, and how to write it (not the expanded cos call of x's dynamics)."""
    text = ("name: u\nhorizon: {steps: 5, dt: 0.1}\nstates: [x, theta]\n"
            "controls: {v: {low: 0, high: 1}, omega: {low: -1, high: 1}}\n"
            "noise: {w: {dist: normal, mean: 0, std: 0.1}}\n"
            "dynamics:\n  x: x + dt*v*cos(theta)\n  theta: theta + dt*omega*w\n"
            "initial: {x: {dist: normal, mean: 0, std: 0.1}, theta: {dist: normal, mean: 0, std: 0.1}}\n"
            "risk: 0.1\nobstacles:\n  - {name: wall, p: 2 - x}\n")
    path = tmp_path / "u.yaml"
    path.write_text(text)
    result = cli("check", path)
    assert result.code == 2, result.stdout
    assert "u.yaml:8: dynamics.theta" in result.stderr and "angle state" in result.stderr
    assert "'w' times 'omega" in result.stderr and "dt*(omega + w)" in result.stderr


def test_a_problem_from_standard_input_is_exit_2_saying_to_give_a_file(cli):
    result = cli("solve", "-")
    assert result.code == 2 and "not from standard input" in result.stderr


def test_a_notebook_shows_a_solution_and_a_report_in_a_few_lines():
    """repr of the API's results: the verdict, the cost and each bound or measured risk, not
    the arrays and documents (they are to_json())."""
    import riskplan

    problem = riskplan.parse_problem(SMALL)
    text = repr(problem)
    assert len(text) < 300 and "5 steps of 0.1" in text and "obstacles [wall 0.1]" in text
    solution = riskplan.solve(problem)
    text = repr(solution)
    assert len(text) < 400 and "status='solved'" in text and "wall" in text and "5 steps x [u]" in text
    report = riskplan.verify(problem, solution, samples=1000)
    text = repr(report)
    assert len(text) < 400 and "passed=True" in text and "samples=1,000" in text and "wall not hit" in text
