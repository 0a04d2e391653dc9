from __future__ import annotations

import io
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROBLEMS = ROOT / "problems"
ASSETS = Path(__file__).resolve().parent / "assets"


@dataclass
class CliResult:
    code: int
    stdout: str
    stderr: str


def run_cli(*args: str) -> CliResult:
    """Run the real entry point (with its exit-code handler) in this process."""
    from riskplan.cli import main

    out, err = io.StringIO(), io.StringIO()
    code = 0
    with redirect_stdout(out), redirect_stderr(err):
        try:
            main([str(a) for a in args])
        except SystemExit as exc:
            code = int(exc.code or 0)
    return CliResult(code, out.getvalue(), err.getvalue())


def assert_confirmed(problem, controls, samples: int = 20_000, seed: int = 11) -> None:
    """Monte Carlo does not refute any risk of the plan (the mission's too, where the file
    sets one): the lower end of every measured risk's 99.9% interval is within it."""
    from riskplan.verify.binomial import clopper_pearson
    from riskplan.verify.montecarlo import simulate

    counts, _ = simulate(problem, controls, samples, seed=seed)
    for o in problem.obstacles:
        hits = int(counts.obstacle_hits[o.name][1:].max())
        assert clopper_pearson(hits, samples)[0] <= o.risk, (o.name, hits)
    if problem.goal is not None:
        assert clopper_pearson(samples - counts.goal_reached, samples)[0] <= problem.goal.risk
    if getattr(problem, "mission_risk", None) is not None:
        assert clopper_pearson(counts.trajectory_hits, samples)[0] <= problem.mission_risk, counts.trajectory_hits


def roughen_certification(monkeypatch, relative: float) -> None:
    """Make the certification's moment error estimates ``relative`` of the moments larger
    (certificates then miss their risks by more than the NLP's margin)."""
    import importlib

    import numpy as np

    certify_module = importlib.import_module("riskplan.solve.certify")
    exact = certify_module.propagate_with_error

    def rougher(system, controls):
        m, e = exact(system, controls)
        return m, e + relative * np.abs(m)

    monkeypatch.setattr(certify_module, "propagate_with_error", rougher)


@pytest.fixture
def cli():
    return run_cli


@pytest.fixture(autouse=True)
def _isolated_cache(tmp_path_factory, monkeypatch):
    monkeypatch.setenv("RISKPLAN_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
    monkeypatch.setenv("COLUMNS", "160")


def problem_text(name: str) -> str:
    return (PROBLEMS / name).read_text()
