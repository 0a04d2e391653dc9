"""The Monte Carlo's evaluation: obstacle polynomials by Horner's scheme, dynamics as a
straight-line program."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PROBLEMS

from riskplan.spec import load_problem
from riskplan.spec.expressions import evaluate, evaluate_all, parse
from riskplan.verify.kernels import StraightLine, evaluator, evaluators, monomials

NAMES = ("x", "y", "z", "w")


def _env(n: int = 2000, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    env = {name: rng.uniform(-2, 2, n) for name in NAMES}
    env.update(t=0.7, k=7.0, dt=0.1)
    return env


@pytest.mark.parametrize("seed", range(6))
def test_random_sums_of_monomials_agree_with_the_tree(seed):
    rng = np.random.default_rng(seed)
    terms = []
    for _ in range(int(rng.integers(4, 25))):
        powers = "*".join(f"{n}**{int(rng.integers(1, 5))}" for n in NAMES if rng.random() < 0.5) or "1"
        terms.append(f"{rng.normal():+.6f}*{powers}")
    text = " ".join(terms) + " - 0.25"
    tree = parse(text, NAMES)
    assert monomials(tree) is not None
    env = _env(seed=seed)
    exact = evaluate(tree, env, np.sin, np.cos)
    fast = evaluator(tree)(env)
    scale = np.max(np.abs(exact)) + 1.0
    assert np.max(np.abs(fast - exact)) <= 1e-12 * scale


@pytest.mark.parametrize("text", ["(x - 3000)**2 + (y - 700)**2 - 0.2**2", "x*y + sin(z) + w + 1",
                                  "x**2/0.3**2 + y**2 + z**2 + w - 1", "(x + y)*(x - y) + z + w + 2"])
def test_anything_else_is_evaluated_as_written(text):
    """Products of sums, trig, division: never expanded (far from the origin that would
    cancel digits), so the values are the tree's exactly."""
    tree = parse(text, NAMES)
    env = _env()
    env["x"] = env["x"] + 3000
    env["y"] = env["y"] + 700
    assert np.array_equal(evaluator(tree)(env), evaluate(tree, env, np.sin, np.cos))


def test_the_shipped_obstacles_evaluate_alike():
    for name in ("underwater_feasible", "aerial", "ground_vehicle"):
        problem = load_problem(PROBLEMS / f"{name}.yaml")
        env = {s: np.random.default_rng(1).uniform(-1, 1, 500) for s in problem.states}
        env.update({p: np.random.default_rng(2).uniform(0, 1, 500) for p in problem.parameters})
        env.update(t=0.4, k=4.0, dt=0.1)
        trees = [o.p.tree for o in problem.obstacles]
        for tree, value in zip(trees, evaluators(trees)(env)):
            np.testing.assert_allclose(value, evaluate(tree, env, np.sin, np.cos), rtol=1e-12, atol=1e-14)


LINES = ["x + dt*(v + z)*cos(y + w)", "y + dt*(v + z)*sin(y + w)", "w + dt*v + z", "x",
         "(x - 1 - z)**2/0.3**2 + (y - w)**2/0.2**2 - 1", "-x**3 + 2*v**2*x - (y*v)**0 + 1/(1 + v**2) + x**-2",
         "dt*v", "3", "pi*x*sin(v) - x*x*x*y - y**5 + y**4*x", "-(x + y)*(v - 2)"]


@pytest.mark.parametrize("shift", [0.0, 3000.0])
def test_a_straight_line_program_gives_the_trees_values_to_the_bit(shift):
    """Shared subtrees once, scratch arrays reused between calls (and by an operation that
    last reads them), the kept values new: the same numbers as the tree walk, call after
    call, and nothing the caller keeps is overwritten."""
    trees = [parse(text, NAMES + ("v", "dt")) for text in LINES]
    line = StraightLine(trees, set(NAMES))
    env = _env(1000)
    env["x"] = env["x"] + shift
    env["v"] = 0.7
    kept = []
    for _ in range(3):
        values = line(env, 1000)
        for text, fast, exact in zip(LINES, values, evaluate_all(trees, env, np.sin, np.cos)):
            assert np.array_equal(np.broadcast_to(fast, (1000,)), np.broadcast_to(exact, (1000,))), text
        kept.append([np.array(v, copy=True) for v in values])
        env = {**env, **{name: values[i] for i, name in enumerate(("x", "y", "w"))}}
    for before, values in zip(kept, kept[1:]):
        assert not np.array_equal(before[0], values[0])  # the state moved, and its copy did not
    assert line({**_env(7), "v": 0.7}, 7)  # another block length: its own scratch arrays
