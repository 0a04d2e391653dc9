"""The CLI over good and broken files: exit codes of the contract and the wording of messages."""

from __future__ import annotations

import json
import os

import pytest
from conftest import ASSETS, PROBLEMS

BROKEN = ASSETS / "broken"

# file -> (line, words the message must contain)
CASES = {
    "yaml_syntax.yaml": (4, ["YAML syntax error"]),
    "empty.yaml": (None, ["the file is empty"]),
    "top_list.yaml": (1, ["top level must be a mapping"]),
    "misspelled_key.yaml": (18, ["unknown key 'obstacels'", "did you mean 'obstacles'"]),
    "steps_zero.yaml": (2, ["horizon.steps", "greater than or equal to 1"]),
    "dt_negative.yaml": (2, ["horizon.dt", "greater than 0"]),
    "risk_out_of_range.yaml": (17, ["risk", "less than 1"]),
    "uniform_order.yaml": (8, ["noise.wv", "low < high"]),
    "normal_std.yaml": (8, ["noise.wv.std", "greater than 0"]),
    "beta_shape.yaml": (16, ["parameters.r.a", "greater than 0"]),
    "gamma_scale.yaml": (16, ["parameters.r.scale"]),
    "truncnormal_empty.yaml": (8, ["truncnormal bounds exclude"]),
    "cauchy.yaml": (8, ["'cauchy' is not supported", "no mean or variance", "supported: uniform"]),
    "unknown_distribution.yaml": (8, ["unknown distribution 'weibull'", "supported: uniform"]),
    "state_without_dynamics.yaml": (9, ["state 'y' has no dynamics"]),
    "dynamics_unknown_state.yaml": (12, ["dynamics for unknown state 'z'"]),
    "undeclared_symbol.yaml": (10, ["unknown symbol 'thetta'", "did you mean 'theta'"]),
    "duplicate_name.yaml": (7, ["'x' is declared twice"]),
    "reserved_name.yaml": (3, ["states[1]", "'t' is reserved"]),
    "obstacle_exp.yaml": (19, ["obstacles[0].p", "'exp(x)' is not supported"]),
    "random_division.yaml": (10, ["division by 'v'", "known numbers"]),
    "dynamics_tan.yaml": (10, ["'tan(theta)' is not supported"]),
    "sin_of_product.yaml": (10, ["'sin(x*y)'", "cannot be carried"]),
    "code_injection.yaml": (19, ["obstacles[0].p", "is not allowed"]),
    "does_not_close.yaml": (10, ["does not close", "dynamics of 'x'"]),
    "cos_control_times_noise.yaml": (10, ["'cos(v*wv)'", "'wv'"]),
    "parameter_in_dynamics.yaml": (10, ["'r' is a parameter", "may not appear here"]),
    "noise_in_obstacle.yaml": (19, ["'wv' is a noise variable", "may not appear here"]),
    "wrong_type.yaml": (2, ["horizon.steps", "valid integer"]),
    "exponential_both.yaml": (16, ["exactly one of rate and scale"]),
    "duplicate_key.yaml": (18, ["duplicate key 'risk'"]),
    "caret_power.yaml": (19, ["write **"]),
    "coefficient_overflow.yaml": (None, ["coefficients overflow", "rescale"]),
    "angle_state_not_additive.yaml": (12, ["angle state", "h + d(controls, noise, t)"]),
    "angle_half_coefficient.yaml": (11, ["non-integer coefficient 0.5"]),
    "mixture_weights.yaml": (8, ["noise.wv", "mixture weights must sum to 1 (got 1.1)"]),
    "mixture_lengths.yaml": (8, ["noise.wv", "1 weights for 2 components"]),
    "mixture_nested.yaml": (8, ["noise.wv.components[0]", "cannot be mixtures"]),
    "mixture_component_key.yaml": (8, ["noise.wv.components[0].sd", "unknown key 'sd'", "did you mean 'std'"]),
    "student_t_df.yaml": (8, ["noise.wv", "student_t needs df > 2", "variance is infinite"]),
    "student_t_alias.yaml": (8, ["unknown distribution 't'", "did you mean 'student_t'"]),
    "student_t_tail.yaml": (8, ["noise 'wv' is student_t(df=3.5", "order 4 and above are infinite",
                                "needs E[wv^4]", "no bound from E[q] and E[q^2]", "df > 4"]),
    "student_t_initial.yaml": (13, ["initial.x", "initial state 'x'", "needs E[x^4]"]),
    "student_t_parameter_order.yaml": (16, ["parameters.r", "parameter 'r'", "order 7 and above",
                                            "lower the moments bound's order on post", "order: auto"]),
}


def test_every_broken_asset_is_covered():
    assert {p.name for p in BROKEN.glob("*.yaml")} == set(CASES)


@pytest.mark.parametrize("name", sorted(CASES))
def test_broken_file_exit_2_with_location(cli, name):
    line, words = CASES[name]
    result = cli("check", BROKEN / name)
    assert result.code == 2, result.stderr
    message = " ".join(result.stderr.split())
    location = f"{name}:{line}" if line else name
    assert location in message
    for word in words:
        assert word in message, message
    assert "Traceback" not in result.stderr
    assert result.stdout == ""


def test_code_injection_is_not_executed(cli):
    marker = "/tmp/riskplan-injected"
    if os.path.exists(marker):
        os.unlink(marker)
    for command in ("check", "solve"):
        assert cli(command, BROKEN / "code_injection.yaml").code == 2
    assert not os.path.exists(marker)


def test_missing_file_and_usage_errors(cli, tmp_path):
    assert cli("check", tmp_path / "nope.yaml").code == 2
    assert cli("solve").code == 2
    assert cli("frobnicate").code == 2
    result = cli("solve", PROBLEMS / "underwater_feasible.yaml", "--transcription", "diagonal")
    assert result.code == 2 and "--transcription" in result.stderr


def test_check_prints_sizes(cli):
    result = cli("check", PROBLEMS / "underwater_feasible.yaml")
    assert result.code == 0, result.stderr
    assert "moments carried" in result.stdout and "66" in result.stdout
    assert "20 variables, 41 constraints" in result.stdout


def test_version(cli):
    result = cli("--version")
    assert result.code == 0 and result.stdout.startswith("riskplan ")


def test_verify_rejects_bad_solution_files(cli, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert cli("verify", PROBLEMS / "underwater_feasible.yaml", bad).code == 2
    short = tmp_path / "short.json"
    short.write_text(json.dumps({"controls": {"v": [1.0], "theta": [0.0]}}))
    result = cli("verify", PROBLEMS / "underwater_feasible.yaml", short)
    assert result.code == 2 and "controls.v must be a list of 10 numbers" in result.stderr


def test_several_errors_in_one_file_are_all_named(cli, tmp_path):
    path = tmp_path / "two.yaml"
    path.write_text(
        "name: two-errors\nhorizon: {steps: 5, dt: 0.1}\nstates: [x]\ncontrols: {u: {}}\n"
        "dynamics: {x: x + u}\ninitial: {x: {dist: normal, mean: 0, std: -1}}\nrisk: 2\n"
        "obstacles:\n  - {name: a, p: x - 1}\n")
    result = cli("check", path)
    assert result.code == 2
    stderr = " ".join(result.stderr.split())   # the console wraps long lines
    assert f"{path}:6: initial.x.std" in stderr and f"{path}:7: risk" in stderr


def test_an_error_to_a_pipe_is_one_line_however_narrow_the_console(tmp_path):
    """Piped stderr is read by scripts and grep: a message longer than the console's width
    is one line, its path unbroken (rich wrapped it at 80 columns, mid-name)."""
    import subprocess
    import sys

    path = tmp_path / ("deep_" * 12) / "problem_with_a_long_name.yaml"
    env = dict(os.environ, COLUMNS="40")
    done = subprocess.run([sys.executable, "-m", "riskplan", "check", str(path)], capture_output=True, text=True,
                          env=env, cwd=tmp_path, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and str(path) in lines[0] and lines[0].startswith("error: ")
