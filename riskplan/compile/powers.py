"""E[q^j] over the parameters, j = 0..order, through q's additive separation.

A chance constraint's q is usually a sum of parts in disjoint variables: a ball is
(x - cx)^2 + (y - cy)^2 + (z - cz)^2 - r^2, four parts, each with its own parameters. The
moments bound needs E_P[q^j] up to j = 8 as polynomials in the state. Expanded, q^8 has
every monomial of degree 16 in the seven variables (aerial.yaml: 93 products of batched
polynomials, 11.5 s every time the rows were bound to a reference, which each solve and
each certification does). With the parts f_1..f_k, whose parameters are independent,

    E_P[q^j] = sum over j_1 + .. + j_k = j of  j! / (j_1! .. j_k!)  prod_i E_P[f_i^(j_i)],

summed one part at a time as a binomial convolution, H_i^(m) = sum_a C(m, a) H_(i-1)^(a)
E_P[f_i^(m-a)]: products of small polynomials in few variables. The polynomials carry their
rounding error bounds (:class:`~riskplan.compile.poly.BatchPoly`) through every product and
sum, as the expansion did.
"""

from __future__ import annotations

from collections.abc import Callable
from math import comb

import numpy as np

from riskplan.compile.poly import BatchPoly


def parts(q: BatchPoly) -> list[BatchPoly]:
    """``q`` as a sum of polynomials in disjoint sets of variables (the connected components
    of the variables that share a monomial; the constant term a part of its own): one part
    where q does not separate."""
    exps = q.exponents()
    n = exps.shape[1]
    parent = list(range(n))

    def root(v: int) -> int:
        while parent[v] != v:
            parent[v] = parent[parent[v]]
            v = parent[v]
        return v

    for row in exps:
        present = np.flatnonzero(row)
        for v in present[1:]:
            parent[root(int(v))] = root(int(present[0]))
    labels = np.array([root(int(np.flatnonzero(row)[0])) if row.any() else -1 for row in exps], dtype=np.int64)
    out = []
    for label in dict.fromkeys(labels.tolist()):
        rows = np.flatnonzero(labels == label)
        out.append(BatchPoly(q.space, q.keys[rows], q.coefs[rows], q.errors[rows], canonical=True))
    return out


def integrated(poly: BatchPoly, first: int, central: Callable[[int, int], np.ndarray]) -> BatchPoly:
    """E over the parameters, the variables ``first``.. of the space (independent, entering
    as E[P] + e): each power e_j^a replaced by ``central(j, order)[a]``, their central moments
    up to ``order``; a polynomial in the other variables, with the rounding bounds of the
    products and of merging the terms that then coincide."""
    exps = poly.exponents()
    coefs, errors = poly.coefs, poly.errors
    if not exps[:, first:].any():
        return poly
    for j in range(exps.shape[1] - first):
        powers = exps[:, first + j]
        if powers.any():
            moments = central(j, int(powers.max()))[powers][:, None]
            coefs = coefs * moments
            errors = errors * np.abs(moments) + 4 * BatchPoly.UNIT * np.abs(coefs)
    exps[:, first:] = 0
    return BatchPoly(poly.space, poly.space.pack(exps), coefs, errors)


#: q^order is expanded where it has at most this many monomials (the count of degree up to
#: order * deg(q) in q's variables): there the expansion is cheap, and the rows' values stay
#: bit for bit as they were (IPOPT's path on some problems turns on the last
#: bit of a row: tests/assets/moments/gusty_posts certifies no start with the rows summed by
#: parts). aerial's balls: 6,435 at order 4 (expanded), 50,388 at 6 and 245,157 at 8 (by parts)
EXPAND_UP_TO = 20_000


def expansion_size(q: BatchPoly, order: int) -> int:
    """The number of monomials of degree up to ``order`` deg(q) in the variables of ``q``."""
    exps = q.exponents()
    variables = int(np.count_nonzero(exps.any(axis=0)))
    degree = int(exps.sum(axis=1).max()) if len(exps) else 0
    return comb(variables + order * degree, variables)


def expected_powers(q: BatchPoly, order: int, expect: Callable[[BatchPoly], BatchPoly],
                    expand_up_to: int = EXPAND_UP_TO) -> list[BatchPoly]:
    """E_P[q^j] for j = 0..order as polynomials without the parameters, ``expect`` taking
    the expectation of one polynomial over its parameters (independent of each other): by
    parts where the expansion of q^order has more than ``expand_up_to`` monomials."""
    pieces = parts(q) if expansion_size(q, order) > expand_up_to else [q]
    total = _powers_of(pieces[0], order, expect)
    for piece in pieces[1:]:
        powers = _powers_of(piece, order, expect)
        total = [_convolved(total, powers, m) for m in range(order + 1)]
    return total


def _powers_of(piece: BatchPoly, order: int, expect: Callable[[BatchPoly], BatchPoly]) -> list[BatchPoly]:
    """E_P[piece^m], m = 0..order: each power one product more than the last."""
    out, power = [BatchPoly.constant(piece.space, np.ones(piece.points)), expect(piece)], piece
    for _ in range(2, order + 1):
        power = power * piece
        out.append(expect(power))
    return out[: order + 1]


def _convolved(left: list[BatchPoly], right: list[BatchPoly], m: int) -> BatchPoly:
    """sum_a C(m, a) left[a] right[m - a]."""
    out = left[m] * right[0]
    for a in range(m):
        term = left[a] * right[m - a]
        out = out + (term * float(comb(m, a)) if comb(m, a) > 1 else term)
    return out
