"""E_P[q^j] through q's additive separation (riskplan.compile.powers): the same polynomials
as the expansion of q^j, within their rounding bounds, and those bounds hold against exact
rational arithmetic, for q that separate and q that do not."""

from __future__ import annotations

from fractions import Fraction
from math import prod

import numpy as np
import pytest

from riskplan.compile.poly import BatchPoly, Space
from riskplan.compile.powers import EXPAND_UP_TO, expansion_size, expected_powers, integrated, parts

STATES = ("dx", "dy", "dz")
PARAMS = ("ex", "ey", "er")
SPACE = Space(STATES + PARAMS)
#: offsets per point: near the obstacle, across it, and 1000 m out (a map frame)
OFFSETS = np.array([0.31, -1.7, 1000.25])


def _central(j: int, order: int) -> np.ndarray:
    """Central moments of ex, ey (normal, std 0.03 and 0.05) and er (uniform, half-width 0.1)."""
    out = np.zeros(order + 1)
    for a in range(0, order + 1, 2):
        if j < 2:
            std = (0.03, 0.05)[j]
            out[a] = std**a * prod(range(a - 1, 0, -2))
        else:
            out[a] = 0.1**a / (a + 1)
    return out


class _Exact:
    """Polynomials with exact rational coefficients, one per point: the reference."""

    def __init__(self, terms: list[dict[tuple[int, ...], Fraction]]):
        self.terms = terms

    @classmethod
    def variable(cls, name: str) -> _Exact:
        key = tuple(int(v == name) for v in STATES + PARAMS)
        return cls([{key: Fraction(1)} for _ in OFFSETS])

    @classmethod
    def constant(cls, values: np.ndarray) -> _Exact:
        return cls([{(0,) * 6: Fraction(float(v))} for v in values])

    def __add__(self, other: _Exact) -> _Exact:
        out = [dict(a) for a in self.terms]
        for o, b in zip(out, other.terms):
            for key, c in b.items():
                o[key] = o.get(key, Fraction(0)) + c
        return _Exact(out)

    def __mul__(self, other: _Exact | float) -> _Exact:
        if not isinstance(other, _Exact):
            return _Exact([{k: c * Fraction(float(other)) for k, c in a.items()} for a in self.terms])
        out = []
        for a, b in zip(self.terms, other.terms):
            o: dict[tuple[int, ...], Fraction] = {}
            for ka, ca in a.items():
                for kb, cb in b.items():
                    key = tuple(x + y for x, y in zip(ka, kb))
                    o[key] = o.get(key, Fraction(0)) + ca * cb
            out.append(o)
        return _Exact(out)

    def expected(self) -> _Exact:
        out = []
        for a in self.terms:
            o: dict[tuple[int, ...], Fraction] = {}
            for key, c in a.items():
                for j, power in enumerate(key[3:]):
                    c *= Fraction(float(_central(j, power)[power]))
                state = key[:3] + (0, 0, 0)
                o[state] = o.get(state, Fraction(0)) + c
            out.append(o)
        return _Exact(out)


def _batch_variable(name: str) -> BatchPoly:
    return BatchPoly.variable(SPACE, name, len(OFFSETS))


def _batch_constant(values: np.ndarray) -> BatchPoly:
    return BatchPoly.constant(SPACE, np.asarray(values, dtype=float))


def _ball(var, const):
    """A ball of uncertain centre (ex, ey) and radius 0.3 + er, the state d about offsets."""
    x, y, z = (var(s) for s in STATES)
    ex, ey, er = (var(p) for p in PARAMS)
    ax = x + const(OFFSETS) + ex * -1.0
    ay = y + const(-0.5 * OFFSETS + 0.2) + ey * -1.0
    az = z + const(np.full(3, 0.1))
    r = const(np.full(3, 0.3)) + er
    return ax * ax + ay * ay + az * az + r * r * -1.0


def _coupled(var, const):
    """A rotated ellipse: a cross term couples x and y (and their parameters): one part."""
    x, y = var("dx") + const(OFFSETS) + var("ex") * -1.0, var("dy") + var("ey") * -1.0
    return x * x * 2.0 + x * y * 0.7 + y * y + const(np.full(3, -0.4))


def _shared(var, const):
    """One parameter in both axes (a centre on the diagonal): x and y in one part."""
    x, y = var("dx") + const(OFFSETS) + var("ex") * -1.0, var("dy") + var("ex") * -1.0
    return x * x + y * y + var("er") * var("er") * var("er") + const(np.full(3, -0.1))


@pytest.mark.parametrize("build, pieces, order", [(_ball, 5, 6), (_coupled, 2, 8), (_shared, 3, 8)])
def test_powers_by_parts_match_the_expansion_and_exact_arithmetic(build, pieces, order):
    q = build(_batch_variable, _batch_constant)
    assert len(parts(q)) == pieces

    def expect(poly: BatchPoly) -> BatchPoly:
        return integrated(poly, len(STATES), _central)

    by_parts = expected_powers(q, order, expect, expand_up_to=0)
    expanded, power = [], _batch_constant(np.ones(3))
    exact_q, exact_power = build(_Exact.variable, _Exact.constant), _Exact.constant(np.ones(3))
    for j in range(order + 1):
        if j:
            power, exact_power = power * q, exact_power * exact_q
        expanded.append(expect(power))
        exact = exact_power.expected()
        for poly in (by_parts[j], expanded[j]):
            keys = [tuple(row) for row in poly.exponents().tolist()]
            assert set(keys) >= {k for point in exact.terms for k, c in point.items() if c}
            for i, key in enumerate(keys):
                for point in range(len(OFFSETS)):
                    truth = exact.terms[point].get(key, Fraction(0))
                    error = abs(Fraction(float(poly.coefs[i, point])) - truth)
                    # the bound is first order: a hair of slack for its own second-order terms
                    assert error <= Fraction(float(poly.errors[i, point])) * (1 + Fraction(1, 10**6)) + \
                        Fraction(1, 10**300), (j, key, point)


def test_only_large_expansions_go_by_parts():
    """The expansion where q^order has few monomials (its rows' values stay bit for bit as they
    were), the parts where it has many (a ball in 3D with four parameters at order 8)."""
    q = _ball(_batch_variable, _batch_constant)
    assert expansion_size(q, 4) <= EXPAND_UP_TO < expansion_size(q, 8)

    def expect(poly: BatchPoly) -> BatchPoly:
        return integrated(poly, len(STATES), _central)

    expanded = expected_powers(q, 4, expect)
    forced = expected_powers(q, 4, expect, expand_up_to=10**9)
    assert all(np.array_equal(a.coefs, b.coefs) for a, b in zip(expanded, forced))


def test_parts_keep_every_term_once():
    q = _ball(_batch_variable, _batch_constant)
    pieces = parts(q)
    assert sum(len(p.keys) for p in pieces) == len(q.keys)
    total = pieces[0]
    for piece in pieces[1:]:
        total = total + piece
    assert np.array_equal(total.keys, q.keys) and np.array_equal(total.coefs, q.coefs)
