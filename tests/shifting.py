"""Moving a problem file to other coordinates: the change of variables x -> x + X0.

Applied to the initial distributions (their location), obstacles, goal and cost
(x replaced by (x - X0)) and the dynamics (x+ = f(x - X0) + X0, which sympy's exact
arithmetic reduces to the original when f is translation invariant). Angle states are
never shifted. The shifted problem is the same problem, so every risk and cost must agree.
"""

from __future__ import annotations

import re
from typing import Any

import yaml

LOCATION_KEYS = {
    "uniform": ("low", "high"), "normal": ("mean",), "beta": ("low", "high"), "gamma": ("loc",),
    "laplace": ("loc",), "exponential": ("loc",), "truncnormal": ("mean", "low", "high"),
    "constant": ("value",), "student_t": ("loc",),
}


def _substitute(text: str, offsets: dict[str, float]) -> str:
    for name, x0 in offsets.items():
        text = re.sub(rf"\b{re.escape(name)}\b", f"({name} - ({x0!r}))", text)
    return text


def _shift_distribution(spec: dict[str, Any], x0: float) -> dict[str, Any]:
    spec = dict(spec)
    dist = spec["dist"]
    if dist == "mixture":
        spec["components"] = [_shift_distribution(c, x0) for c in spec["components"]]
        return spec
    if dist == "beta":
        spec.setdefault("low", 0)
        spec.setdefault("high", 1)
    if dist in ("gamma", "exponential", "student_t"):
        spec.setdefault("loc", 0)
    for key in LOCATION_KEYS[dist]:
        spec[key] = f"({spec[key]}) + ({x0!r})"
    return spec


def shift_problem(text: str, offsets: dict[str, float]) -> str:
    """The problem ``text`` with every state in ``offsets`` moved by its offset."""
    data = yaml.safe_load(text)
    for name, x0 in offsets.items():
        data["initial"][name] = _shift_distribution(data["initial"][name], x0)
    dynamics = {}
    for state, expr in data["dynamics"].items():
        new = _substitute(str(expr), offsets)
        if state in offsets:
            new = f"{new} + ({offsets[state]!r})"
        dynamics[state] = new
    data["dynamics"] = dynamics
    for obstacle in data.get("obstacles", []):
        obstacle["p"] = _substitute(str(obstacle["p"]), offsets)
    if "goal" in data:
        data["goal"]["p"] = _substitute(str(data["goal"]["p"]), offsets)
    cost = data.get("cost") or {}
    for key in ("stage", "terminal"):
        if key in cost:
            cost[key] = _substitute(str(cost[key]), offsets)
    return yaml.safe_dump(data, sort_keys=False)
