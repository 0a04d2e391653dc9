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

import itertools
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from riskplan.spec.expressions import Tree, evaluate, walk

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
            value = _into_page(np.multiply, value, x)
            own = isinstance(value, np.ndarray) and value.ndim > 0
        if part is not None:
            if own:
                value += _run(part, env)
            else:
                value = _into_page(np.add, value, _run(part, env))
                own = isinstance(value, np.ndarray) and value.ndim > 0
    return value


#: where in its 4 KiB page the next array from :func:`page_array` starts (bytes): every
#: multiple of 64 in turn, 576 bytes apart
_OFFSETS = itertools.cycle([k * 576 % 4096 for k in range(64)])


def page_array(n: int) -> np.ndarray:
    """An empty float array of length ``n``, aligned to 64 bytes, that starts 576 bytes
    further into its 4 KiB page than the last one. Large arrays from malloc all start 16
    bytes into a page; operations on several of them (the obstacles' and dynamics' arrays
    of one block) then ran 2-3x slower than on arrays spread over their pages
    (underwater_feasible's obstacles: 2.5-3 ms against 0.8-0.9 ms per block of 32,768)."""
    buffer = np.empty(n + 512)
    start = ((next(_OFFSETS) - buffer.ctypes.data) % 4096) // 8
    return buffer[start:start + n]


def _into_page(ufunc: Any, a: Any, b: Any) -> Any:
    """``ufunc(a, b)``, into a :func:`page_array` where the result is a 1-D array."""
    shape = np.broadcast_shapes(np.shape(a), np.shape(b))
    return ufunc(a, b, out=page_array(shape[0])) if len(shape) == 1 else ufunc(a, b)


def horner_scheme(tree: Tree) -> Any | None:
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
    scheme = horner_scheme(tree)
    if scheme is None:
        return lambda env: evaluate(tree, env, np.sin, np.cos)
    return lambda env: _run(scheme, env)


def evaluators(trees: list[Tree], arrays: set[str] | None = None) -> Callable[..., list[Any]]:
    """One function for several trees: the sums of monomials by Horner's scheme, the rest as
    written, sharing their powers and sin/cos calls: with the names of the environment's
    arrays (of length ``n``, the function's second argument) as a :class:`StraightLine`,
    else by :func:`evaluate_all`."""
    from riskplan.spec.expressions import evaluate_all

    schemes = {i: scheme for i, scheme in enumerate(map(horner_scheme, trees)) if scheme is not None}
    others = [i for i in range(len(trees)) if i not in schemes]
    rest = [trees[i] for i in others]
    line = StraightLine(rest, arrays) if arrays is not None else None

    def run(env: Mapping[str, Any], n: int | None = None) -> list[Any]:
        values: list[Any] = [None] * len(trees)
        assert line is None or n is not None, "the block's length is needed with arrays"
        rest_values = evaluate_all(rest, env, np.sin, np.cos) if line is None else line(env, n)  # type: ignore[arg-type]
        for i, value in zip(others, rest_values):
            values[i] = value
        for i, scheme in schemes.items():
            values[i] = _run(scheme, env)
        return values

    return run


class StraightLine:
    """Several trees as one straight-line numpy program, for the Monte Carlo's dynamics:
    each distinct subtree once (x and y share dt*(v + w), sin and cos their angle), every
    array operation into one of a few scratch arrays reused from call to call (an
    operation may overwrite an operand it is the last to read), scalar parts as numbers.
    The operations are :func:`riskplan.spec.expressions.evaluate`'s in its order (left to
    right, powers by repeated squaring), so the values are the same to the bit. ``arrays``
    names the symbols whose values are arrays (of one block's length ``n``); the trees'
    values are new arrays, which the caller may keep, or numbers."""

    def __init__(self, trees: list[Tree], arrays: set[str]):
        self._arrays = arrays
        self._ops: list[tuple[Any, int, Any, Any]] = []   # (ufunc, out, a, b)
        self._refs: dict[Tree, Any] = {}
        roots = [self._ref(tree) for tree in trees]
        self.roots = roots
        self._buffers, self._fresh, self._count = _allocate(self._ops, roots)
        self._scratch: dict[int, list[np.ndarray]] = {}

    def _ref(self, tree: Tree) -> Any:
        """An operand: ("num", value), ("scalar", tree) (evaluated as written when run),
        ("folded", ufunc, a, b) (an operation on numbers, done when run), ("env", name) (an
        array of the environment), or ("op", i), the array the program's i-th operation
        computes."""
        if tree in self._refs:
            return self._refs[tree]
        kind = tree[0]
        if kind == "num":
            ref: Any = ("num", tree[1])
        elif not any(node[0] == "sym" and node[1] in self._arrays for node in walk(tree)):
            ref = ("scalar", tree)
        elif kind == "sym":
            ref = ("env", tree[1])
        elif kind in ("add", "mul"):
            ufunc = np.add if kind == "add" else np.multiply
            ref = self._ref(tree[1][0])
            for child in tree[1][1:]:
                ref = self._op(ufunc, ref, self._ref(child))
        elif kind == "neg":
            ref = self._op(np.negative, self._ref(tree[1]))
        elif kind == "div":
            ref = self._op(np.divide, self._ref(tree[1]), self._ref(tree[2]))
        elif kind == "pow":
            ref = self._power(self._ref(tree[1]), tree[2])
        else:
            ref = self._op(np.sin if tree[1] == "sin" else np.cos, self._ref(tree[2]))
        self._refs[tree] = ref
        return ref

    def _op(self, ufunc: Any, a: Any, b: Any = None) -> Any:
        numbers = ("num", "scalar", "folded")
        if a[0] in numbers and (b is None or b[0] in numbers):
            return ("folded", ufunc, a, b)  # of numbers only: a number when run
        self._ops.append((ufunc, len(self._ops), a, b))
        return ("op", len(self._ops) - 1)

    def _power(self, base: Any, n: int) -> Any:
        if n == 0:
            return self._op(np.add, self._op(np.multiply, base, ("num", 0)), ("num", 1))
        if n < 0:
            return self._op(np.divide, ("num", 1), self._power(base, -n))
        result, square = None, base
        while n:
            if n & 1:
                result = square if result is None else self._op(np.multiply, result, square)
            n >>= 1
            if n:
                square = self._op(np.multiply, square, square)
        return result

    def __call__(self, env: Mapping[str, Any], n: int) -> list[Any]:
        scratch = self._scratch.get(n)
        if scratch is None:
            scratch = self._scratch[n] = [page_array(n) for _ in range(self._count)]
        values: list[Any] = [None] * len(self._ops)

        def value(ref: Any) -> Any:
            kind = ref[0]
            if kind == "op":
                return values[ref[1]]
            if kind == "env":
                return env[ref[1]]
            if kind == "num":
                return ref[1]
            if kind == "scalar":
                return evaluate(ref[1], env, np.sin, np.cos)
            return ref[1](value(ref[2])) if ref[3] is None else ref[1](value(ref[2]), value(ref[3]))

        for ufunc, i, a, b in self._ops:
            args = (value(a),) if b is None else (value(a), value(b))
            values[i] = ufunc(*args, out=page_array(n) if i in self._fresh else scratch[self._buffers[i]])
        return [value(root) for root in self.roots]


def _allocate(ops: list[tuple[Any, int, Any, Any]], roots: list[Any]) -> tuple[dict[int, int], set[int], int]:
    """Scratch arrays for the operations' values: op -> buffer, by liveness (a buffer is
    free again after the last operation that reads it, and that operation may write into
    it); the roots' operations write new arrays. Returns (buffers, fresh ops, count)."""
    last: dict[int, int] = {}
    for _ufunc, i, a, b in ops:
        for ref in (a, b):
            for j in _reads(ref):
                last[j] = i
    fresh = {root[1] for root in roots if root[0] == "op"}
    for root in roots:
        for j in _reads(root):
            last[j] = len(ops)  # read by the caller: never free
    buffers: dict[int, int] = {}
    free: list[int] = []
    count = 0
    for _ufunc, i, a, b in ops:
        for j in {j for ref in (a, b) for j in _reads(ref)}:
            if last.get(j) == i and j in buffers:
                free.append(buffers[j])
        if i in fresh:
            continue
        if free:
            buffers[i] = free.pop()
        else:
            buffers[i] = count
            count += 1
    return buffers, fresh, count


def _reads(ref: Any) -> list[int]:
    """The operations whose values an operand reads."""
    if ref is None:
        return []
    if ref[0] == "op":
        return [ref[1]]
    if ref[0] == "folded":
        return _reads(ref[2]) + _reads(ref[3])
    return []
