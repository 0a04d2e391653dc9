"""The transition grouped by shared polynomials: A(u)[i, j] = scale_e * P_g(u), where the
entries e whose polynomials in the features agree up to a factor share one P_g.

For additive dynamics the P_g are the moments of the increment, and there are far fewer of
them than entries: underwater_feasible with the moments bound at order 8 has 25,075,286
transition triplets (one per entry and feature) in 135,751 entries and 862 polynomials of
160,131 terms. Everything that evaluates A(u) (the NLP's step, the propagation, the
certification's) evaluates the polynomials once and scales them, a hundred times less work
than summing the triplets. Grouped once, when the system is compiled (and cached with it).

Scaling a polynomial reproduces an entry's own coefficients only to rounding: the error of
each term, with each coefficient's own accuracy (see :func:`coefficient_accuracy`), is kept
as ``poly_errors``, so that the certification accounts for both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

UNIT = 2.0**-53
#: a transition coefficient computed through cancellation is known to this many units of
#: rounding times the sum of the magnitudes of what was added up to it
COEFFICIENT_ROUNDING = 16 * UNIT


@dataclass
class SharedPolynomials:
    """``count`` polynomials P_g = sum_f poly_coefs * F[poly_feats] (terms sorted by
    polynomial: ``poly_starts`` where each begins) and the entries (column-major, as CasADi
    stores sparse matrices) A[entry_rows, entry_cols] = entry_scale * P[entry_group].
    ``poly_errors``: for each term, a bound on |c_e - entry_scale_e * poly_coef| / |scale_e|
    plus the coefficient's own accuracy, over the entries e of its polynomial."""

    count: int
    poly_feats: np.ndarray
    poly_coefs: np.ndarray
    entry_rows: np.ndarray
    entry_cols: np.ndarray
    entry_group: np.ndarray
    entry_scale: np.ndarray
    poly_errors: np.ndarray
    poly_starts: np.ndarray

    @property
    def poly_rows(self) -> np.ndarray:
        """Each term's polynomial."""
        return np.repeat(np.arange(self.count), np.diff(np.r_[self.poly_starts, len(self.poly_coefs)]))

    def polynomials(self, features: np.ndarray, coefs: np.ndarray | None = None) -> np.ndarray:
        """P_g for the feature values ``features`` (in their dtype); ``coefs`` instead of
        ``poly_coefs`` (the errors, for the first-order effect of the coefficients')."""
        coefs = self.poly_coefs if coefs is None else coefs
        if not len(coefs):
            return np.zeros(self.count, dtype=features.dtype)
        return np.add.reduceat(coefs.astype(features.dtype) * features[self.poly_feats], self.poly_starts)

    def entries(self, features: np.ndarray) -> np.ndarray:
        """A(u)'s non-zeros, in the order of ``entry_rows`` and ``entry_cols``."""
        return self.entry_scale.astype(features.dtype) * self.polynomials(features)[self.entry_group]


def coefficient_accuracy(transition: dict[str, np.ndarray], moment_accuracy: float) -> np.ndarray:
    """Each transition coefficient's relative accuracy: at least the noise moments' stated
    accuracy; where the compiler's sums cancelled (sin^2 = 1 - cos^2 at high powers of an
    angle state: coefficients 1e9 times smaller than their parts), their rounding plus the
    error bounds of the noise moments in every part (``errs``), which add up over the parts
    however much the parts cancel: a small trigonometric moment that only a sum of
    exponentials gives is accurate against E[|w|^p], not against itself
    (riskplan.moments.trig_moment_with_error), and every moment only to its stated accuracy
    of its own part. (Granting the parts' errors only beyond the stated accuracy of the
    coefficient undercounted them where the parts cancel: on tests/assets/unicycle.yaml at
    order 4, 75% of the coefficients by up to 5x.)"""
    coefs = np.abs(transition["coefs"])
    mags = transition.get("mags")
    if mags is None or len(mags) != len(coefs):
        return np.full(len(coefs), moment_accuracy)
    errs = transition.get("errs")
    with np.errstate(divide="ignore", invalid="ignore"):
        absolute = COEFFICIENT_ROUNDING * mags
        if errs is not None and len(errs) == len(coefs):
            absolute = absolute + errs
        return np.maximum(moment_accuracy, np.where(coefs > 0, absolute / coefs, 0.0))


def _mixed(values: np.ndarray) -> np.ndarray:
    """A 64-bit mix of each value (splitmix64's finalizer), wrapping as unsigned integers."""
    z = values.astype(np.uint64) + np.uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


def _segment_keys(feats: np.ndarray, key_coefs: np.ndarray, starts: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """For each segment (entry), the index of the first segment with the same features and
    the same normalized coefficients (compared by their bits): segments are matched by a
    hash of their terms and positions, and every match is checked term by term (a segment
    whose hash collides with an unequal one is matched by its terms alone)."""
    n = len(feats)
    segment = np.repeat(np.arange(len(starts)), lengths)
    position = np.arange(n) - starts[segment]
    bits = key_coefs.view(np.uint64)
    term = _mixed(_mixed(feats.astype(np.uint64) ^ (position.astype(np.uint64) << np.uint64(40))) ^ bits)
    hashed = np.add.reduceat(term, starts) if n else term
    hashed ^= _mixed(lengths.astype(np.uint64))
    _, first, inverse = np.unique(hashed, return_index=True, return_inverse=True)
    first_equal = first[inverse.ravel()]
    candidate = starts[first_equal][segment] + position
    differs = (feats != feats[candidate]) | (bits != bits[candidate]) | (lengths[first_equal] != lengths)[segment]
    for e in np.unique(segment[differs]).tolist():   # hash collisions: rare, matched one by one
        a, b = starts[e], starts[e] + lengths[e]
        for other in range(e):
            c = starts[other]
            if (lengths[other] == lengths[e] and first_equal[other] == other
                    and np.array_equal(feats[c:c + lengths[e]], feats[a:b])
                    and np.array_equal(bits[c:c + lengths[e]], bits[a:b])):
                first_equal[e] = other
                break
        else:
            first_equal[e] = e
    return first_equal


def shared_polynomials(transition: dict[str, np.ndarray], n: int, moment_accuracy: float = 1e-14) -> SharedPolynomials:
    """Group the transition's triplets (see the module's text); polynomials are numbered in
    the order of their first entry by (row, col)."""
    rows, cols = transition["rows"], transition["cols"]
    feats, coefs = transition["feats"], transition["coefs"]
    accuracy = coefficient_accuracy(transition, moment_accuracy)
    n_feats = int(feats.max(initial=0)) + 1
    if n * n * n_feats < 2**62:   # one sort of one integer key: 12x faster than lexsort's three
        order = np.argsort((rows.astype(np.int64) * n + cols) * n_feats + feats, kind="stable")
    else:
        order = np.lexsort((feats, cols, rows))
    rows, cols, feats, coefs, accuracy = rows[order], cols[order], feats[order], coefs[order], accuracy[order]
    pair = rows.astype(np.int64) * n + cols
    starts = np.flatnonzero(np.r_[True, pair[1:] != pair[:-1]]) if len(pair) else np.zeros(0, np.int64)
    ends = np.r_[starts[1:], len(pair)].astype(np.int64)
    lengths = ends - starts
    # each entry's polynomial divided by its coefficient of largest magnitude (the first
    # such), so that entries equal up to a factor get the same key
    segment = np.repeat(np.arange(len(starts)), lengths)
    size = np.abs(coefs)
    largest = np.flatnonzero(size == np.maximum.reduceat(size, starts)[segment]) if len(pair) else starts
    _, first = np.unique(segment[largest], return_index=True)
    lead = coefs[largest[first]]
    normed = coefs / lead[segment] if len(pair) else coefs
    key_coefs = np.round(normed, 12) + 0.0  # + 0.0: -0.0 and 0.0 are one key
    first_equal = _segment_keys(feats, key_coefs, starts, lengths)
    leaders = np.unique(first_equal)               # sorted: the order of first appearance
    groups = np.searchsorted(leaders, first_equal)
    # every triplet's term in its polynomial: the leader's triplet at the same position
    term_of = starts[leaders][groups][segment] + (np.arange(len(pair)) - starts[segment])
    lengths_of = lengths[leaders]
    poly_starts = np.r_[0, np.cumsum(lengths_of)[:-1]].astype(np.int64) if len(leaders) else np.zeros(0, np.int64)
    within = np.arange(int(lengths_of.sum())) - np.repeat(poly_starts, lengths_of)
    poly_terms = np.repeat(starts[leaders], lengths_of) + within
    position = np.full(len(pair), -1, dtype=np.int64)
    position[poly_terms] = np.arange(len(poly_terms))
    scale = lead[segment]
    error = (np.abs(coefs - scale * normed[term_of]) + accuracy * np.abs(coefs)) / np.abs(scale)
    poly_errors = np.zeros(len(poly_terms))
    np.maximum.at(poly_errors, position[term_of], error)
    e_rows, e_cols = rows[starts].astype(np.int64), cols[starts].astype(np.int64)
    ccs = np.lexsort((e_rows, e_cols))  # column-major, as CasADi stores sparse matrices
    return SharedPolynomials(
        len(leaders), feats[poly_terms], normed[poly_terms],
        e_rows[ccs], e_cols[ccs], groups[ccs], lead[ccs].astype(float), poly_errors, poly_starts,
    )


def shared_of(system: Any) -> SharedPolynomials:
    """``system.groups``, or (a system made without them) grouped now, once per transition."""
    if system.groups is not None:
        return system.groups
    made = system.functions.get("groups")
    if made is None or made[0] is not system.transition["coefs"]:
        made = system.functions["groups"] = (
            system.transition["coefs"], shared_polynomials(system.transition, system.size, system.moment_accuracy))
    return made[1]
