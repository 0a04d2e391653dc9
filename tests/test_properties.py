"""Property-based tests: random problem files never crash the tool, and the exact moments
of random closing dynamics match Monte Carlo."""

from __future__ import annotations

import copy
import math

import numpy as np
import yaml
from conftest import ASSETS, run_cli
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from riskplan.compile import compile_problem
from riskplan.compile.centre import recentred
from riskplan.spec import problem_from_text
from riskplan.verify.montecarlo import simulate

BASE = yaml.safe_load((ASSETS / "broken" / "uniform_order.yaml").read_text().replace(
    "low: 0.1, high: -0.1", "low: -0.1, high: 0.1"))

garbage = st.one_of(
    st.none(), st.booleans(), st.integers(-5, 5), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12), st.lists(st.integers(), max_size=3),
    st.sampled_from(["x**2", "exp(x)", "x/y", "sin(x*y)", "__import__('os')", "cauchy", "1e400", "pi/3",
                     "x + ", "cos(theta)", "wv", "r", "t", "{dist: normal}", ""]),
    st.dictionaries(st.sampled_from(["dist", "low", "high", "std", "p", "a"]),
                    st.one_of(st.text(max_size=5), st.floats(-2, 2)), max_size=3),
)


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, prefix + (key,))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _paths(value, prefix + (i,))


PATHS = [p for p in _paths(BASE) if p]


@st.composite
def mutated_files(draw):
    data = copy.deepcopy(BASE)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        parent = data
        try:
            for part in path[:-1]:
                parent = parent[part]
            if draw(st.booleans()) and isinstance(parent, dict):
                parent.pop(path[-1], None)
            else:
                parent[path[-1]] = draw(garbage)
        except (KeyError, IndexError, TypeError):
            continue
    return yaml.safe_dump(data, sort_keys=False)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(text=mutated_files())
def test_random_files_compile_or_are_rejected_with_exit_2(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("prop") / "problem.yaml"
    path.write_text(text)
    result = run_cli("check", path)
    assert result.code in (0, 2), result.stderr
    assert "Traceback" not in result.stderr and "internal error" not in result.stderr


distributions = st.one_of(
    st.builds(lambda a, w: {"dist": "uniform", "low": a, "high": a + w}, st.floats(-0.2, 0.2), st.floats(0.05, 0.3)),
    st.builds(lambda m, s: {"dist": "normal", "mean": m, "std": s}, st.floats(-0.1, 0.1), st.floats(0.01, 0.2)),
    st.builds(lambda a, b: {"dist": "beta", "a": a, "b": b, "low": -0.2, "high": 0.2},
              st.floats(0.5, 5), st.floats(0.5, 5)),
    st.builds(lambda k, s: {"dist": "gamma", "shape": k, "scale": s}, st.floats(1, 4), st.floats(0.01, 0.05)),
    st.builds(lambda s: {"dist": "laplace", "loc": 0.0, "scale": s}, st.floats(0.01, 0.1)),
)
coef = st.floats(-1.5, 1.5).map(lambda v: round(v, 3))


@st.composite
def closing_problems(draw):
    """Dynamics affine in x and y (coefficients in controls and noise), plus an optional
    angle state: every update keeps the weighted degree, so the basis closes."""
    angle = draw(st.booleans())
    a, b, c, d, e, f = (draw(coef) for _ in range(6))
    x = f"{a}*x + {b}*y + dt*u + {c}*w1"
    y = f"{d}*y + {e}*x*w2 + dt*u*w1 + {f}*dt"
    states = ["x", "y"]
    dynamics = {"x": x, "y": y}
    if angle:
        states.append("h")
        dynamics["x"] += " + dt*cos(h + w2)"
        dynamics["y"] += " + dt*sin(2*h)"
        dynamics["h"] = "h + dt*(u + w1)"
    problem = {
        "name": "random", "horizon": {"steps": draw(st.integers(1, 3)), "dt": 0.2}, "states": states,
        "controls": {"u": {}},
        "noise": {"w1": draw(distributions), "w2": draw(distributions)},
        "dynamics": dynamics,
        "initial": {s: draw(distributions) for s in states},
        "parameters": {"r": draw(distributions)},
        "risk": 0.1,
        # two moments of q, so that the basis stays within what 60,000 samples estimate (the
        # default moments bound carries degree-16 moments, whose Laplace tails they do not)
        "bound": "vp",
        "obstacles": [{"name": "o", "p": "(x - 1)**2 + (y + r)**2 - 0.25"}],
    }
    return yaml.safe_dump(problem, sort_keys=False), draw(st.floats(-1, 1))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=closing_problems())
def test_random_closing_dynamics_match_monte_carlo(case):
    text, u = case
    problem = problem_from_text(text)
    controls = np.full((problem.steps, 1), u)
    system = recentred(compile_problem(problem), controls)
    exact = system.propagate(controls)[-1]
    n = 60_000
    _, traj = simulate(problem, controls, n, seed=4, keep=n)
    final = traj[-1]
    columns = {s: final[:, j] - (system.reference[-1, j] if s in system.shifted else 0.0)
               for j, s in enumerate(problem.states)}
    for s in system.angle_states:
        columns[f"cos({s})"] = np.cos(columns[s])
        columns[f"sin({s})"] = np.sin(columns[s])
    for i, mono in enumerate(system.basis):
        values = np.ones(n)
        for name, power in zip(system.aug_vars, mono):
            if power:
                values = values * columns[name] ** power
        se = values.std() / math.sqrt(n)
        assert abs(values.mean() - exact[i]) <= 6 * se + 1e-12, (system.monomial_name(i), values.mean(), exact[i])
