"""The transition grouped by shared polynomials (riskplan.compile.groups): it reproduces the
compiled triplets' sums, its error terms bound what the grouping changes, and the grouping
is the same whether or not entries' hashes collide."""

from __future__ import annotations

import numpy as np
import pytest

from riskplan.compile import compile_problem
from riskplan.compile import groups as groups_module
from riskplan.compile.groups import shared_polynomials
from riskplan.spec import load_problem
from tests.conftest import ASSETS, PROBLEMS

FILES = [PROBLEMS / "underwater_feasible.yaml", PROBLEMS / "aerial.yaml", ASSETS / "unicycle.yaml",
         ASSETS / "moments" / "scaled_thrust.yaml"]


def _triplet_entries(system, features: np.ndarray) -> np.ndarray:
    """A(u) summed straight from the triplets, dense."""
    tr, n = system.transition, system.size
    A = np.zeros(n * n)
    np.add.at(A, tr["rows"] * n + tr["cols"], tr["coefs"] * features[tr["feats"]])
    return A.reshape(n, n)


def _grouped_dense(groups, values: np.ndarray, n: int) -> np.ndarray:
    A = np.zeros(n * n)
    A[groups.entry_rows * n + groups.entry_cols] = values
    return A.reshape(n, n)


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_grouped_entries_are_the_triplets_sums_within_their_error_terms(path):
    system = compile_problem(load_problem(path))
    groups = system.shared()
    assert groups.count < len(groups.entry_rows) or len(groups.entry_rows) < 50   # they share
    rng = np.random.default_rng(4)
    for k in (0, system.steps - 1):
        u = rng.uniform(-2.0, 2.0, len(system.controls))
        F = system.feature_values(u, k)
        exact = _triplet_entries(system, F)
        grouped = _grouped_dense(groups, groups.entries(F), system.size)
        # the grouping's own error terms bound the difference (they carry each coefficient's
        # stated accuracy too, so they are at least the rounding of the triplets' sums)
        errors = groups.polynomials(np.abs(F), groups.poly_errors)[groups.entry_group]
        bound = _grouped_dense(groups, np.abs(groups.entry_scale) * errors, system.size)
        scale = np.abs(exact).max()
        assert np.all(np.abs(exact - grouped) <= bound)
        # the step map and the propagation use the grouped entries
        assert np.allclose(system.compiled_step(u, k), exact, rtol=1e-12, atol=1e-14 * scale)


def _dict_grouping(transition, n):
    """The grouping by a dictionary of each entry's features and normalized coefficients."""
    rows, cols, feats, coefs = (transition[k] for k in ("rows", "cols", "feats", "coefs"))
    order = np.lexsort((feats, cols, rows))
    rows, cols, feats, coefs = rows[order], cols[order], feats[order], coefs[order]
    keys: dict[tuple[int, int], list] = {}
    for r, c, f, v in zip(rows.tolist(), cols.tolist(), feats.tolist(), coefs.tolist()):
        keys.setdefault((r, c), []).append((f, v))
    index: dict[tuple, int] = {}
    out = {}
    for pair, terms in keys.items():
        lead = max(terms, key=lambda t: abs(t[1]))[1]
        first_largest = next(v for _, v in terms if abs(v) == abs(lead))
        key = tuple((f, round(v / first_largest, 12) + 0.0) for f, v in terms)
        out[pair] = index.setdefault(key, len(index))
    return out, len(index)


def test_the_grouping_is_the_same_when_every_hash_collides(monkeypatch):
    system = compile_problem(load_problem(ASSETS / "unicycle.yaml"))
    honest = shared_polynomials(system.transition, system.size)
    monkeypatch.setattr(groups_module, "_mixed", lambda values: np.zeros(len(values), dtype=np.uint64))
    collided = shared_polynomials(system.transition, system.size)
    for field in ("poly_rows", "poly_feats", "poly_coefs", "entry_rows", "entry_cols", "entry_group",
                  "entry_scale", "poly_errors", "poly_starts"):
        assert np.array_equal(getattr(honest, field), getattr(collided, field)), field
    expected, count = _dict_grouping(system.transition, system.size)
    assert honest.count == count
    got = {(r, c): g for r, c, g in zip(honest.entry_rows.tolist(), honest.entry_cols.tolist(),
                                        honest.entry_group.tolist())}
    assert got == expected


def test_a_cached_system_has_its_groups_and_a_system_without_them_groups_on_first_use():
    import dataclasses

    system = compile_problem(load_problem(PROBLEMS / "underwater_feasible.yaml"))
    assert system.groups is not None
    bare = dataclasses.replace(system, groups=None, functions={})
    made = bare.shared()
    assert made is bare.shared()   # once
    assert np.array_equal(made.entry_group, system.groups.entry_group)
    u = np.array([1.1, 0.7])
    assert np.allclose(bare.propagate(np.tile(u, (bare.steps, 1))), system.propagate(np.tile(u, (system.steps, 1))),
                       rtol=0, atol=0)


def test_a_pickled_system_keeps_its_groups_not_its_triplets_and_plans_the_same():
    import pickle

    from riskplan.solve.certify import certify

    system = compile_problem(load_problem(PROBLEMS / "underwater_feasible.yaml"))
    data = pickle.dumps(system)
    loaded = pickle.loads(data)
    assert "coefs" not in loaded.transition and loaded.transition_terms == len(system.transition["coefs"])
    assert len(data) < 0.5 * len(pickle.dumps(system.transition))
    controls = np.tile([1.1, 0.7], (system.steps, 1))
    assert np.array_equal(loaded.propagate(controls), system.propagate(controls))
    assert loaded.control_periods() == system.control_periods()
    a, b = certify(system, controls), certify(loaded, controls)
    assert [c.to_json() for c in a.constraints] == [c.to_json() for c in b.constraints]
