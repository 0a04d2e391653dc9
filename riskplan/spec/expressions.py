"""Expressions of problem files: parsed from a whitelist, never evaluated as code.

User text goes through :func:`ast.parse` (which only builds a syntax tree) and a
walk that accepts numbers, declared names, ``pi``, ``+ - * / **`` and calls of
``sin``/``cos``. The result is a small tree of tuples, plain data that the later
stages evaluate with their own backends (sympy in ``compile``, CasADi in ``nlp``,
numpy in ``verify``):

- ``("num", value, exact)``: a number; ``exact`` is its decimal text for exact arithmetic
- ``("sym", name)``
- ``("add", (a, b, ...))`` and ``("mul", (a, b, ...))``
- ``("neg", a)``, ``("div", a, b)`` (b free of random quantities, checked by the caller)
- ``("pow", base, n)`` with an integer ``n``
- ``("call", "sin" | "cos", arg)``
"""

from __future__ import annotations

import ast
import difflib
import math
from collections.abc import Callable, Iterable, Mapping
from typing import Any

Tree = tuple[Any, ...]

FUNCTIONS = ("sin", "cos")
UNSUPPORTED_FUNCTIONS = {
    "sqrt": "exact moments are carried only through polynomials, sin and cos",
    "exp": "exact moments are carried only through polynomials, sin and cos",
    "tan": "tan is unbounded and has no exact moments",
    "abs": "abs is not polynomial",
    "log": "log is not polynomial",
}
RESERVED = ("t", "k", "dt", "pi", "sin", "cos", "sqrt", "exp", "tan", "abs")
MAX_TEXT = 20_000
MAX_POWER = 64


class ExpressionError(ValueError):
    """A rule of the expression language was broken; ``term`` names the culprit."""

    def __init__(self, message: str, term: str | None = None):
        self.term = term
        super().__init__(message)


def did_you_mean(name: str, candidates: Iterable[str]) -> str | None:
    close = difflib.get_close_matches(name, list(candidates), n=1, cutoff=0.6)
    return close[0] if close else None


def parse(text: str | int | float, names: Iterable[str] = (),
          declared: Mapping[str, str] | None = None, where: str | None = None) -> Tree:
    """Parse ``text`` into a tree; ``names`` are the symbols it may use besides ``pi``.
    ``declared`` (name -> what it is) and ``where`` explain a declared name used where it
    may not be."""
    if isinstance(text, bool):
        raise ExpressionError("expected an expression or a number, got a boolean")
    if isinstance(text, (int, float)):
        return _number(float(text), repr(text))
    if not isinstance(text, str):
        raise ExpressionError(f"expected an expression (a string), got {type(text).__name__}")
    if len(text) > MAX_TEXT:
        raise ExpressionError(f"expression is longer than {MAX_TEXT} characters")
    src = text.strip()
    if not src:
        raise ExpressionError("expression is empty")
    try:
        node = ast.parse(src, mode="eval")
    except SyntaxError as exc:
        where = f" at column {exc.offset}" if exc.offset else ""
        raise ExpressionError(f"not a valid expression{where}: {exc.msg}") from None
    allowed = set(names) | {"pi"}
    return _Walker(src, allowed, declared or {}, where).visit(node.body)


def _number(value: float, exact: str) -> Tree:
    if not math.isfinite(value):
        raise ExpressionError(f"number {exact} is not finite")
    return ("num", value, exact)


class _Walker:
    def __init__(self, src: str, allowed: set[str], declared: Mapping[str, str], where: str | None):
        self.src = src
        self.allowed = allowed
        self.declared = declared
        self.where = where

    def term(self, node: ast.AST) -> str:
        return ast.get_source_segment(self.src, node) or ast.dump(node)

    def visit(self, node: ast.AST) -> Tree:
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
                raise ExpressionError(f"'{self.term(node)}' is not a number", self.term(node))
            return _number(float(node.value), repr(node.value))
        if isinstance(node, ast.Name):
            name = node.id
            if name in self.allowed:
                return ("sym", name)
            if name in FUNCTIONS or name in UNSUPPORTED_FUNCTIONS:
                raise ExpressionError(f"'{name}' is a function: call it as {name}(...)", name)
            if name in self.declared:
                where = f" ({self.where})" if self.where else ""
                raise ExpressionError(
                    f"'{name}' is {self.declared[name]}, which may not appear here{where}", name)
            hint = did_you_mean(name, self.allowed)
            extra = f"; did you mean '{hint}'?" if hint else ""
            raise ExpressionError(
                f"unknown symbol '{name}': it is not declared where this expression may use it{extra}",
                name,
            )
        if isinstance(node, ast.UnaryOp):
            if isinstance(node.op, ast.USub):
                return _neg(self.visit(node.operand))
            if isinstance(node.op, ast.UAdd):
                return self.visit(node.operand)
            raise ExpressionError(f"operator in '{self.term(node)}' is not allowed", self.term(node))
        if isinstance(node, ast.BinOp):
            return self.binop(node)
        if isinstance(node, ast.Call):
            return self.call(node)
        raise ExpressionError(
            f"'{self.term(node)}' is not allowed in an expression: use numbers, declared names, "
            "+ - * / **, sin and cos",
            self.term(node),
        )

    def binop(self, node: ast.BinOp) -> Tree:
        left, right = node.left, node.right
        if isinstance(node.op, ast.Add):
            return ("add", (self.visit(left), self.visit(right)))
        if isinstance(node.op, ast.Sub):
            return ("add", (self.visit(left), _neg(self.visit(right))))
        if isinstance(node.op, ast.Mult):
            return ("mul", (self.visit(left), self.visit(right)))
        if isinstance(node.op, ast.Div):
            return ("div", self.visit(left), self.visit(right))
        if isinstance(node.op, ast.Pow):
            base = self.visit(left)
            exponent = self.visit(right)
            if not is_constant(exponent):
                raise ExpressionError(
                    f"exponent in '{self.term(node)}' must be a number", self.term(node)
                )
            value = evaluate_constant(exponent)
            if value != int(value):
                raise ExpressionError(
                    f"exponent in '{self.term(node)}' must be an integer", self.term(node)
                )
            if abs(value) > MAX_POWER:
                raise ExpressionError(
                    f"exponent in '{self.term(node)}' exceeds {MAX_POWER}", self.term(node)
                )
            return ("pow", base, int(value))
        if isinstance(node.op, ast.BitXor):
            raise ExpressionError(
                f"'^' in '{self.term(node)}' is not a power: write ** (x**2)", self.term(node)
            )
        raise ExpressionError(f"operator in '{self.term(node)}' is not allowed", self.term(node))

    def call(self, node: ast.Call) -> Tree:
        func = node.func
        if not isinstance(func, ast.Name):
            raise ExpressionError(
                f"'{self.term(node)}' is not allowed: only sin(...) and cos(...) may be called",
                self.term(node),
            )
        name = func.id
        if name in UNSUPPORTED_FUNCTIONS:
            raise ExpressionError(
                f"'{self.term(node)}' is not supported: {UNSUPPORTED_FUNCTIONS[name]}",
                self.term(node),
            )
        if name not in FUNCTIONS:
            raise ExpressionError(
                f"'{self.term(node)}' is not allowed: only sin(...) and cos(...) may be called",
                self.term(node),
            )
        if len(node.args) != 1 or node.keywords:
            raise ExpressionError(f"{name} takes exactly one argument", self.term(node))
        return ("call", name, self.visit(node.args[0]))


def _neg(tree: Tree) -> Tree:
    if tree[0] == "num":
        return _number(-tree[1], "-" + tree[2] if not tree[2].startswith("-") else tree[2][1:])
    return ("neg", tree)


# --- inspection --------------------------------------------------------------------


def symbols(tree: Tree) -> set[str]:
    kind = tree[0]
    if kind == "num":
        return set()
    if kind == "sym":
        return {tree[1]}
    if kind in ("add", "mul"):
        out: set[str] = set()
        for child in tree[1]:
            out |= symbols(child)
        return out
    if kind in ("neg", "pow"):
        return symbols(tree[1])
    if kind == "div":
        return symbols(tree[1]) | symbols(tree[2])
    if kind == "call":
        return symbols(tree[2])
    raise AssertionError(kind)


def is_constant(tree: Tree) -> bool:
    return symbols(tree) <= {"pi"}


def walk(tree: Tree) -> Iterable[Tree]:
    yield tree
    kind = tree[0]
    if kind in ("add", "mul"):
        for child in tree[1]:
            yield from walk(child)
    elif kind in ("neg", "pow"):
        yield from walk(tree[1])
    elif kind == "div":
        yield from walk(tree[1])
        yield from walk(tree[2])
    elif kind == "call":
        yield from walk(tree[2])


def to_text(tree: Tree) -> str:
    """Readable text of a tree (for messages and reports)."""
    kind = tree[0]
    if kind == "num":
        return tree[2]
    if kind == "sym":
        return tree[1]
    if kind == "add":
        return "(" + " + ".join(to_text(c) for c in tree[1]) + ")"
    if kind == "mul":
        return "*".join(to_text(c) for c in tree[1])
    if kind == "neg":
        return "-" + to_text(tree[1])
    if kind == "div":
        return f"{to_text(tree[1])}/{to_text(tree[2])}"
    if kind == "pow":
        return f"{to_text(tree[1])}**{tree[2]}"
    return f"{tree[1]}({to_text(tree[2])})"


# --- evaluation ---------------------------------------------------------------------


def evaluate(tree: Tree, env: Mapping[str, Any], sin: Callable[[Any], Any] = math.sin,
             cos: Callable[[Any], Any] = math.cos) -> Any:
    """Evaluate with Python operators, so numbers, numpy arrays and CasADi
    expressions all work; ``sin``/``cos`` come from the backend. Powers of a symbol are
    computed once per call (polynomial obstacles repeat them in every term)."""
    return _evaluate(tree, env, sin, cos, {})


def evaluate_all(trees: list[Tree], env: Mapping[str, Any], sin: Callable[[Any], Any] = math.sin,
                 cos: Callable[[Any], Any] = math.cos) -> list[Any]:
    """Evaluate several trees in one environment, sharing powers of symbols and sin/cos
    calls between them (dynamics of x and y repeat sin(theta + w); obstacles repeat x**2)."""
    cache: dict = {}
    return [_evaluate(tree, env, sin, cos, cache) for tree in trees]


def _evaluate(tree: Tree, env: Mapping[str, Any], sin, cos, powers: dict) -> Any:
    kind = tree[0]
    if kind == "num":
        return tree[1]
    if kind == "sym":
        name = tree[1]
        if name == "pi" and "pi" not in env:
            return math.pi
        return env[name]
    if kind == "add":
        children = tree[1]
        value = _evaluate(children[0], env, sin, cos, powers)
        for child in children[1:]:
            value = value + _evaluate(child, env, sin, cos, powers)
        return value
    if kind == "mul":
        children = tree[1]
        value = _evaluate(children[0], env, sin, cos, powers)
        for child in children[1:]:
            value = value * _evaluate(child, env, sin, cos, powers)
        return value
    if kind == "neg":
        return -_evaluate(tree[1], env, sin, cos, powers)
    if kind == "div":
        return _evaluate(tree[1], env, sin, cos, powers) / _evaluate(tree[2], env, sin, cos, powers)
    if kind == "pow":
        n = tree[2]
        key = (tree[1][1], n) if tree[1][0] == "sym" else None
        if key is not None and key in powers:
            return powers[key]
        base = _evaluate(tree[1], env, sin, cos, powers)
        if n == 0:
            value = base * 0 + 1
        elif n < 0:
            value = 1 / _power(base, -n)
        else:
            value = _power(base, n)
        if key is not None:
            powers[key] = value
        return value
    if kind == "call":
        if tree in powers:
            return powers[tree]
        arg = _evaluate(tree[2], env, sin, cos, powers)
        value = sin(arg) if tree[1] == "sin" else cos(arg)
        powers[tree] = value
        return value
    raise AssertionError(kind)


def _power(base: Any, n: int) -> Any:
    """Integer power by repeated squaring: for numpy arrays far faster than ``**``, which
    goes through the C library's pow."""
    if n == 1:
        return base
    result = None
    square = base
    while n:
        if n & 1:
            result = square if result is None else result * square
        n >>= 1
        if n:
            square = square * square
    return result


def evaluate_constant(tree: Tree) -> float:
    value = evaluate(tree, {"pi": math.pi})
    value = float(value)
    if not math.isfinite(value):
        raise ExpressionError("constant expression is not a finite number")
    return value


def parse_number(text: str | int | float) -> float:
    """A number written as a constant expression of numbers and ``pi``."""
    tree = parse(text, ())
    return evaluate_constant(tree)


def to_sympy(tree: Tree, table: Mapping[str, Any]) -> Any:
    """The exact sympy expression of a tree; ``table`` maps names to sympy objects."""
    import sympy as sp

    kind = tree[0]
    if kind == "num":
        try:
            return sp.Rational(tree[2])
        except (TypeError, ValueError):
            return sp.Float(tree[1])
    if kind == "sym":
        if tree[1] == "pi" and "pi" not in table:
            return sp.pi
        return table[tree[1]]
    if kind == "add":
        return sp.Add(*[to_sympy(c, table) for c in tree[1]])
    if kind == "mul":
        return sp.Mul(*[to_sympy(c, table) for c in tree[1]])
    if kind == "neg":
        return -to_sympy(tree[1], table)
    if kind == "div":
        return to_sympy(tree[1], table) / to_sympy(tree[2], table)
    if kind == "pow":
        return to_sympy(tree[1], table) ** tree[2]
    fn = sp.sin if tree[1] == "sin" else sp.cos
    return fn(to_sympy(tree[2], table))
