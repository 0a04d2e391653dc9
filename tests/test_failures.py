"""Infeasible problems, solver failures, interrupts and internal errors: a clear answer and
the contract's exit code every time, and nothing lost."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from conftest import ASSETS, PROBLEMS, ROOT

pytestmark = pytest.mark.slow


def test_iteration_limit_is_a_solver_failure(cli, tmp_path):
    out = tmp_path / "plan.json"
    result = cli("solve", PROBLEMS / "underwater_feasible.yaml", "--max-iter", "3", "-o", out)
    assert result.code == 4
    message = " ".join(result.stderr.split())
    assert "Maximum_Iterations_Exceeded" in message
    doc = json.loads(out.read_text())
    assert doc["status"] == "solver_failed" and doc["solver_status"] == "Maximum_Iterations_Exceeded"
    # the best point is saved, and verify measures it but refuses to pass it
    result = cli("verify", PROBLEMS / "underwater_feasible.yaml", out, "--samples", "5000")
    assert result.code == 1 and "plan not solved" in result.stderr


def test_exploding_moments_are_a_solver_failure(cli, tmp_path):
    out = tmp_path / "plan.json"
    result = cli("solve", ASSETS / "exploding.yaml", "-o", out)
    assert result.code == 4
    assert "NaN or Inf" in " ".join(result.stderr.split())
    assert json.loads(out.read_text())["status"] == "solver_failed"


def test_goal_inside_an_obstacle_is_infeasible(cli, tmp_path):
    out = tmp_path / "plan.json"
    result = cli("solve", ASSETS / "goal_in_obstacle.yaml", "-o", out)
    assert result.code == 3
    message = " ".join(result.stderr.split())
    assert "no plan found that the bound certifies" in message
    assert "wall" in message and "step(s) 8" in message and "needed <= 0.1" in message
    # the diagnosis's own words: what the search could not do, and with what held
    assert "a search could not keep E[p] > 0 for every obstacle at every step" in message
    assert "with the goal certified at its risk (obstacles: wall" in message


def test_min_risk_on_the_faithful_underwater_problem(cli, tmp_path):
    out = tmp_path / "plan.json"
    result = cli("solve", PROBLEMS / "underwater.yaml", "--min-risk", "-o", out)
    assert result.code == 0, result.stderr
    doc = json.loads(out.read_text())
    info = doc["min_risk"]
    # the bound cannot certify a goal risk below about 0.75 (VP) or 0.81 (Cantelli)
    assert info["vp"]["goal"] == pytest.approx(0.75, abs=0.02)
    assert info["cantelli"]["goal"] == pytest.approx(0.81, abs=0.02)
    assert info["goal"] == info["vp"]["goal"]
    # while the true miss of such a plan is far smaller: no open-loop plan can miss less
    # than 1 - pi/4 = 0.215, and the bound costs the difference
    assert 0.2 < info["goal_measured"] < 0.5
    assert 0 < info["obstacles"] < 0.1
    assert "smallest goal risk certified" in result.stdout


def test_internal_error_is_exit_5_with_one_line(cli, monkeypatch, tmp_path):
    import riskplan.inspection

    def broken(*args, **kwargs):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(riskplan.inspection, "check_file", broken)
    result = cli("check", PROBLEMS / "underwater_feasible.yaml")
    assert result.code == 5
    assert "internal error: ZeroDivisionError: boom (rerun with --debug)" in " ".join(result.stderr.split())
    assert "Traceback" not in result.stderr
    result = cli("check", PROBLEMS / "underwater_feasible.yaml", "--debug")
    assert result.code == 5 and "Traceback" in result.stderr


def _interrupt(args, wait, cwd):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "riskplan", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(wait)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err


@pytest.mark.parametrize("command", ["verify", "solve"])
def test_ctrl_c_exits_130_and_writes_nothing(tmp_path, command):
    plan = tmp_path / "plan.json"
    plan.write_text(json.dumps({"controls": {"v": [1.0] * 10, "theta": [1.0] * 10}}))
    target = tmp_path / "out.json"
    if command == "verify":
        args = ["verify", str(PROBLEMS / "underwater_feasible.yaml"), str(plan), "-n", "100000000", "-o", str(target)]
    else:
        # a long horizon from the usual starts keeps IPOPT busy (36 s) when the signal arrives
        # (from the coarse plan it was done in 7 s, once before the signal)
        text = (PROBLEMS / "underwater_feasible.yaml").read_text()
        long = tmp_path / "long.yaml"
        long.write_text(text.replace("horizon: {steps: 10, dt: 0.1}", "horizon: {steps: 320, dt: 0.003125}"))
        args = ["solve", str(long), "--transcription", "multiple", "--no-coarse", "-o", str(target)]
    code, err = _interrupt(args, 6.0, tmp_path)
    assert code == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert not target.exists()
    assert not [p for p in os.listdir(tmp_path) if p.endswith(".tmp")]


def test_a_ctrl_c_that_casadi_absorbed_is_still_honoured():
    """CasADi swallows a KeyboardInterrupt raised inside its calls (a 320-step solve
    interrupted while its NLP was built ran to the end and exited 0): the signal is recorded,
    and the next check raises, once."""
    from riskplan import interrupts

    previous = signal.getsignal(signal.SIGINT)
    try:
        interrupts.install()
        assert signal.getsignal(signal.SIGINT) is interrupts.handler
        interrupts.check()  # nothing recorded yet
        try:
            interrupts.handler(signal.SIGINT, None)  # what CasADi then absorbs
        except KeyboardInterrupt:
            pass
        with pytest.raises(KeyboardInterrupt):
            interrupts.check()
        interrupts.check()  # forgotten once raised
    finally:
        signal.signal(signal.SIGINT, previous)


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path):
    from riskplan.report.files import write_json

    target = tmp_path / "plan.json"
    write_json(target, {"status": "solved"})
    with pytest.raises(ValueError):
        write_json(target, {"status": float("nan")})  # not JSON: fails before the rename
    assert json.loads(target.read_text()) == {"status": "solved"}
    assert os.listdir(tmp_path) == ["plan.json"]


def test_min_risk_search_that_certifies_nothing_is_exit_4(cli, monkeypatch, tmp_path):
    """A search that certified no plan below risk 1 says so (exit 4), instead of reporting
    1.0 as the smallest risk."""
    import importlib

    search = importlib.import_module("riskplan.solve.search")
    monkeypatch.setattr(search, "best_common_obstacle_ratio",
                        lambda system, transcription, plan, *args, **kwargs: (-1.0, plan, 0))
    result = cli("solve", PROBLEMS / "underwater_feasible.yaml", "--min-risk", "-o", tmp_path / "plan.json",
                 "--no-cache")
    assert result.code == 4, result.stderr
    assert "did not converge" in result.stdout + result.stderr
    doc = json.loads((tmp_path / "plan.json").read_text())
    assert doc["min_risk"]["converged"] is False


def test_the_python_api_honours_a_ctrl_c_that_casadi_absorbed(monkeypatch):
    """In a notebook nothing installs the command line's handler: solve and verify record
    Ctrl-C themselves while they run, raise at the end one that was absorbed, put the
    previous handler back, and forget a Ctrl-C that already stopped them."""
    import importlib

    from riskplan import api, interrupts

    planner = importlib.import_module("riskplan.solve.planner")
    problem = api.load_problem(PROBLEMS / "underwater_feasible.yaml")
    previous = signal.getsignal(signal.SIGINT)
    seen = []
    build = planner.build

    def absorbed(*args, **kwargs):
        seen.append(signal.getsignal(signal.SIGINT))
        try:
            interrupts.handler(signal.SIGINT, None)  # raised inside CasADi, which carries on
        except KeyboardInterrupt:
            pass
        return build(*args, **kwargs)

    monkeypatch.setattr(planner, "build", absorbed)
    with pytest.raises(KeyboardInterrupt):
        api.solve(problem, jobs=1)
    assert seen and seen[0] is interrupts.handler
    assert signal.getsignal(signal.SIGINT) is previous
    monkeypatch.setattr(planner, "build", build)
    assert api.solve(problem, jobs=1).solved  # the Ctrl-C that stopped the first is forgotten


@pytest.mark.parametrize("landing", ["python", "conversion"])
def test_a_ctrl_c_inside_the_progress_callback_stops_ipopt_without_a_traceback(capfd, landing):
    """Ctrl-C can land while IPOPT's iteration callback runs (the status line's progress):
    inside numpy's conversion of a CasADi matrix it surfaces as a SystemError, which CasADi
    printed with its traceback before carrying on (seen once in CI). The callback instead stops
    IPOPT, and the solve raises KeyboardInterrupt after it."""
    from riskplan import api, interrupts

    problem = api.load_problem(PROBLEMS / "underwater_feasible.yaml")
    calls = []

    def progress(message: str) -> None:
        if "iteration" in message:
            calls.append(message)
            if landing == "python":
                interrupts.handler(signal.SIGINT, None)   # the signal, raised in the callback
            interrupts._seen.append(signal.SIGINT)
            raise SystemError("<function DM.__array__> returned a result with an exception set")

    with pytest.raises(KeyboardInterrupt):
        api.solve(problem, starts=1, jobs=1, progress=progress, cache=False)
    assert len(calls) == 1        # IPOPT stopped at the next iteration
    err = capfd.readouterr().err
    assert "Traceback" not in err and "Error calling" not in err
    assert not interrupts.pending()
