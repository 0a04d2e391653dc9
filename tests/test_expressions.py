"""The expression language: a whitelist, never evaluation of user text."""

from __future__ import annotations

import math

import pytest

from riskplan.spec import expressions as ex


def test_parse_and_evaluate():
    tree = ex.parse("x + dt*(v + wv)*cos(theta + wth) - 0.3**2", ["x", "dt", "v", "wv", "theta", "wth"])
    env = {"x": 1.0, "dt": 0.1, "v": 2.0, "wv": 0.0, "theta": 0.0, "wth": 0.0}
    assert ex.evaluate(tree, env) == pytest.approx(1.0 + 0.2 - 0.09)
    assert ex.symbols(tree) == {"x", "dt", "v", "wv", "theta", "wth"}


def test_numbers_as_constant_expressions():
    assert ex.parse_number("pi/3 - 0.1") == pytest.approx(math.pi / 3 - 0.1)
    assert ex.parse_number(2) == 2.0


@pytest.mark.parametrize("text,needle", [
    ("__import__('os').system('touch /tmp/riskplan-pwned')", "not allowed"),
    ("x.__class__", "not allowed"),
    ("exp(x)", "not supported"),
    ("tan(x)", "not supported"),
    ("sqrt(x)", "not supported"),
    ("x^2", "write **"),
    ("x**x", "must be a number"),
    ("x**0.5", "must be an integer"),
    ("foo + x", "unknown symbol 'foo'"),
    ("lambda: 1", "not allowed"),
    ("[x]", "not allowed"),
    ("x +", "not a valid expression"),
    ("'a'", "not a number"),
    ("x**1000", "exceeds"),
])
def test_rejected(text, needle, tmp_path):
    with pytest.raises(ex.ExpressionError) as info:
        ex.parse(text, ["x"])
    assert needle in str(info.value)
    import os

    assert not os.path.exists("/tmp/riskplan-pwned")


def test_did_you_mean():
    with pytest.raises(ex.ExpressionError, match="did you mean 'theta'"):
        ex.parse("thetta + 1", ["theta", "x"])


def test_exact_decimal_for_sympy():
    import sympy as sp

    tree = ex.parse("0.42*x", ["x"])
    x = sp.Symbol("x")
    assert ex.to_sympy(tree, {"x": x}) == sp.Rational(21, 50) * x
