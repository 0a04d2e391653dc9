"""Faster numpy evaluation of what the Monte Carlo evaluates most: obstacle polynomials.

A polynomial written out as a sum of monomials with numeric coefficients (as the paper's
degree-5 obstacle is) is evaluated by Horner's scheme, one variable at a time: about two
array operations per term instead of four, and no powers (underwater_feasible's blob: 1.7 ms
-> 0.7 ms per block of 32,768 samples). Horner's scheme with the same coefficients rounds no
worse than the sum of powers. Anything else (products of sums, sin/cos, division by a
symbol) is evaluated as written, by :func:`riskplan.spec.expressions.evaluate`, so that
nothing is expanded: expanding (x - 3000)^2 would cancel digits far from the origin.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from riskplan.spec.expressions import Tree, evaluate

Monomial = tuple[tuple[str, int], ...]   # (symbol, power) pairs, sorted


def _factor(tree: Tree) -> tuple[float, dict[str, int]] | None:
    kind = tree[0]
    if kind == "num":
        return float(tree[1]), {}
    if kind == "sym":
        return 1.0, {tree[1]: 1}
    if kind == "pow" and tree[1][0] == "sym" and isinstance(tree[2], int) and tree[2] >= 0:
        return 1.0, {tree[1][1]: tree[2]}
    if kind == "neg":
        inner = _factor(tree[1])
        return None if inner is None else (-inner[0], inner[1])
    if kind == "mul":
        coef, powers = 1.0, {}  # type: ignore[var-annotated]
        for child in tree[1]:
            part = _factor(child)
            if part is None:
                return None
            coef *= part[0]
            for name, n in part[1].items():
                powers[name] = powers.get(name, 0) + n
        return coef, powers
    return None


def monomials(tree: Tree) -> dict[Monomial, float] | None:
    """The tree as {monomial: coefficient} if it is written as a sum of monomials, else None."""
    stack: list[tuple[Tree, float]] = [(tree, 1.0)]
    out: dict[Monomial, float] = {}
    while stack:
        node, sign = stack.pop()
        if node[0] == "add":
            stack.extend((child, sign) for child in node[1])
            continue
        if node[0] == "neg" and node[1][0] == "add":
            stack.append((node[1], -sign))
            continue
        part = _factor(node)
        if part is None:
            return None
        key = tuple(sorted((n, p) for n, p in part[1].items() if p))
        out[key] = out.get(key, 0.0) + sign * part[0]
    return out


def _scheme(terms: dict[Monomial, float], names: tuple[str, ...]) -> Any:
    """Horner's scheme as nested data, made once: a number, or (name, [sub-scheme or None
    for each power from the highest down to 0])."""
    if not names:
        return sum(terms.values())
    name, rest = names[0], names[1:]
    by_power: dict[int, dict[Monomial, float]] = {}
    for mono, coef in terms.items():
        power = dict(mono).get(name, 0)
        by_power.setdefault(power, {})[tuple(m for m in mono if m[0] != name)] = coef
    return name, [_scheme(by_power[p], rest) if p in by_power else None for p in range(max(by_power), -1, -1)]


def _run(scheme: Any, env: Mapping[str, Any]) -> Any:
    """The scheme's value; after its first product the running value is an array of its own
    (every array of the environment has the block's shape), updated in place
    (underwater_feasible's blob: 1.5 ms -> 0.6 ms per block of 32,768 samples)."""
    if not isinstance(scheme, tuple):
        return scheme
    name, parts = scheme
    x = env[name]
    value = _run(parts[0], env)
    own = False
    for part in parts[1:]:
        if own:
            value *= x
        else:
            value = value * x
            own = isinstance(value, np.ndarray) and value.ndim > 0
        if part is not None:
            if own:
                value += _run(part, env)
            else:
                value = value + _run(part, env)
                own = isinstance(value, np.ndarray) and value.ndim > 0
    return value


def _horner_of(tree: Tree) -> Any | None:
    """Horner's scheme for ``tree`` where it is a sum of at least a few monomials, else None."""
    terms = monomials(tree)
    if terms is None or len(terms) < 4:
        return None
    # the variable with the highest degree outermost: the fewest multiplications
    degree: dict[str, int] = {}
    for mono in terms:
        for name, power in mono:
            degree[name] = max(degree.get(name, 0), power)
    return _scheme(terms, tuple(sorted(degree, key=lambda n: (-degree[n], n))))


def evaluator(tree: Tree) -> Callable[[Mapping[str, Any]], Any]:
    """A function of the environment that evaluates ``tree`` (by Horner's scheme where it is
    a sum of monomials with at least a few terms)."""
    scheme = _horner_of(tree)
    if scheme is None:
        return lambda env: evaluate(tree, env, np.sin, np.cos)
    return lambda env: _run(scheme, env)


def evaluators(trees: list[Tree]) -> Callable[[Mapping[str, Any]], list[Any]]:
    """One function for several trees: the sums of monomials by Horner's scheme, the rest as
    written, sharing their powers and sin/cos calls (:func:`evaluate_all`)."""
    from riskplan.spec.expressions import evaluate_all

    schemes = {i: scheme for i, scheme in enumerate(map(_horner_of, trees)) if scheme is not None}
    others = [i for i in range(len(trees)) if i not in schemes]
    rest = [trees[i] for i in others]

    def run(env: Mapping[str, Any]) -> list[Any]:
        values: list[Any] = [None] * len(trees)
        for i, value in zip(others, evaluate_all(rest, env, np.sin, np.cos)):
            values[i] = value
        for i, scheme in schemes.items():
            values[i] = _run(scheme, env)
        return values

    return run
