"""The compile cache never serves a system compiled by other compiler code."""

from __future__ import annotations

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
