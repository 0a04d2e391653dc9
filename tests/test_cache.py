"""The compile cache never serves a system compiled by other compiler code."""

from __future__ import annotations

import os

import pytest
from conftest import PROBLEMS

from riskplan.compile import cache
from riskplan.spec import load_problem


def test_an_edited_compiler_never_reads_a_stale_entry(monkeypatch):
    problem = load_problem(PROBLEMS / "underwater_feasible.yaml")
    assert cache.compiled(problem)[1] is False
    assert cache.compiled(problem)[1] is True
    monkeypatch.setattr(cache, "_COMPILER_HASH", "a different compiler")
    assert cache.compiled(problem)[1] is False  # recompiled, not the old pickle


def test_the_key_covers_the_compiler_source():
    digest = cache.compiler_hash()
    assert len(digest) == 64 and digest == cache.compiler_hash()
    assert cache.cache_key("abc") != cache.cache_key("abd")


def test_the_cache_keeps_to_its_size_limit_dropping_the_least_recently_used(monkeypatch, tmp_path):
    import os
    import time

    from conftest import ASSETS

    monkeypatch.setenv("RISKPLAN_CACHE_DIR", str(tmp_path))
    problems = [load_problem(path) for path in (PROBLEMS / "underwater_feasible.yaml", PROBLEMS / "aerial.yaml",
                                                ASSETS / "homotopy" / "integrator_post.yaml")]
    keys = [cache.cache_key(p.fingerprint()) for p in problems]
    for p in problems[:2]:
        cache.compiled(p)
    sizes = {key: (tmp_path / f"{key}.pkl").stat().st_size for key in keys[:2]}
    past = time.time() - 100
    os.utime(tmp_path / f"{keys[0]}.pkl", (past, past))
    os.utime(tmp_path / f"{keys[1]}.pkl", (past + 1, past + 1))
    assert cache.compiled(problems[0])[1] is True          # loaded: now the most recently used
    elsewhere = tmp_path / "elsewhere"
    monkeypatch.setenv("RISKPLAN_CACHE_DIR", str(elsewhere))
    cache.compiled(problems[2])
    newest = (elsewhere / f"{keys[2]}.pkl").stat().st_size
    monkeypatch.setenv("RISKPLAN_CACHE_DIR", str(tmp_path))
    # room for the newest entry and one more of these two, not both
    room = newest + max(sizes.values()) + 0.5 * min(sizes.values())
    monkeypatch.setenv("RISKPLAN_CACHE_MB", str(room / 2**20))
    cache.compiled(problems[2])
    left = {path.stem for path in tmp_path.glob("*.pkl")}
    assert keys[2] in left and keys[0] in left and keys[1] not in left
    # a limit below one entry keeps the entry just written, and only it
    monkeypatch.setenv("RISKPLAN_CACHE_MB", "0")
    cache.compiled(problems[1])
    assert {path.stem for path in tmp_path.glob("*.pkl")} == {keys[1]}
    monkeypatch.setenv("RISKPLAN_CACHE_MB", "lots")          # unreadable: the default limit
    assert cache.limit_bytes() == cache.LIMIT_MB * 2**20


def test_the_compiled_kernels_count_towards_the_limit_and_go_least_recently_used_first(monkeypatch, tmp_path):
    import os
    import time

    monkeypatch.setenv("RISKPLAN_CACHE_DIR", str(tmp_path))
    native = tmp_path / "native"
    native.mkdir()
    (native / "building").mkdir()                      # a build in progress: not an entry
    old, recent = native / "old.so", native / "recent.so"
    for path, age in ((old, 200), (recent, 100)):
        path.write_bytes(b"\0" * 300_000)
        os.utime(path, (time.time() - age, time.time() - age))
    problem = load_problem(PROBLEMS / "underwater_feasible.yaml")
    entry = cache.cache_key(problem.fingerprint())
    cache.compiled(problem)
    size = (tmp_path / f"{entry}.pkl").stat().st_size
    monkeypatch.setenv("RISKPLAN_CACHE_MB", str((size + 400_000) / 2**20))
    (tmp_path / f"{entry}.pkl").unlink()
    cache.compiled(problem)
    assert recent.exists() and not old.exists() and (native / "building").is_dir()


def test_a_validated_problem_is_read_back_without_the_schema(tmp_path):
    """The second load of an unchanged file comes from the problem cache, equal to the first,
    and a process that reads it back imports neither the schema's pydantic models nor YAML;
    an edited file is validated again (its errors found), and the same text under another
    path names that path."""
    import subprocess
    import sys

    from conftest import ROOT

    from riskplan.errors import InputError
    from riskplan.spec import load_problem

    path = tmp_path / "p.yaml"
    path.write_text((PROBLEMS / "underwater_feasible.yaml").read_text())
    first = load_problem(path)
    again = load_problem(path)
    assert again == first and again is not first and again.file == str(path)
    script = ("import sys, riskplan; p = riskplan.load_problem(sys.argv[1]); "
              "print(p.name, 'riskplan.spec.schema' in sys.modules, 'yaml' in sys.modules)")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True, text=True, env=env)
    assert out.stdout.split() == [first.name, "False", "False"], out.stderr
    other = tmp_path / "q.yaml"
    other.write_text(path.read_text())
    assert load_problem(other).file == str(other)
    path.write_text(path.read_text().replace("std: 0.1", "std: -0.1", 1) if "std: 0.1" in path.read_text()
                    else path.read_text().replace("risk: 0.1", "risk: 1.5", 1))
    with pytest.raises(InputError):
        load_problem(path)
