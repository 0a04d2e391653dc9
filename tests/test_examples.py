"""The paper's Examples 2 and 3 as tests of the compiler and of the risk contours."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import PROBLEMS

from riskplan import distributions as d
from riskplan.compile import compile_problem
from riskplan.spec import load_scene, problem_from_text
from riskplan.verify.contour import risk_contours

EXAMPLE3 = """
name: example3
horizon: {steps: 1, dt: 1}
states: [x, theta]
controls: {v: {}}
noise: {w: {dist: uniform, low: -0.1, high: 0.1}}
dynamics:
  x: x + v*cos(theta)
  theta: theta + w
initial:
  x: {dist: uniform, low: 0, high: 1}
  theta: {dist: uniform, low: 0, high: 1}
"""


def test_example3_moment_maps_equal_the_papers():
    """x+ = x + v cos(theta), theta+ = theta + w: with the c^2 + s^2 = 1 reduction off and
    every order-1 and order-2 monomial of (x, c, s) requested, the compiled map restricted
    to them is the paper's A_mom1 and A_mom2 at w ~ uniform[-0.1, 0.1]."""
    names = ["x", "cos(theta)", "sin(theta)"]
    order1 = [{n: 1} for n in names]
    order2 = []
    for a, b in itertools.combinations_with_replacement(names, 2):
        mono: dict[str, int] = {}
        mono[a] = mono.get(a, 0) + 1
        mono[b] = mono.get(b, 0) + 1
        order2.append(mono)
    system = compile_problem(problem_from_text(EXAMPLE3), pythagorean=False,
                             extra_monomials=order1 + order2)
    w = d.Uniform(-0.1, 0.1)
    mc = d.trig_moment(w, 0, [(1.0, 1, 0)])
    ms = d.trig_moment(w, 0, [(1.0, 0, 1)])
    mc2 = d.trig_moment(w, 0, [(1.0, 2, 0)])
    mcs = d.trig_moment(w, 0, [(1.0, 1, 1)])
    ms2 = d.trig_moment(w, 0, [(1.0, 0, 2)])
    v = 0.7
    A = system.transition_matrix(np.array([v]), 0)

    def index(mono):
        vec = [0] * len(system.aug_vars)
        for name, power in mono.items():
            vec[system.aug_vars.index(name)] = power
        return system.index(tuple(vec))

    rows1 = [index(m) for m in order1]
    paper1 = np.array([[1, v, 0], [0, mc, -ms], [0, ms, mc]])
    assert np.allclose(A[np.ix_(rows1, rows1)], paper1, atol=1e-12)
    # paper's order: x^2, x c, x s, c^2, c s, s^2
    paper_order = [{"x": 2}, {"x": 1, "cos(theta)": 1}, {"x": 1, "sin(theta)": 1},
                   {"cos(theta)": 2}, {"cos(theta)": 1, "sin(theta)": 1}, {"sin(theta)": 2}]
    rows2 = [index(m) for m in paper_order]
    paper2 = np.array([
        [1, 2 * v, 0, v**2, 0, 0],
        [0, mc, -ms, v * mc, -v * ms, 0],
        [0, ms, mc, v * ms, v * mc, 0],
        [0, 0, 0, mc2, -2 * mcs, ms2],
        [0, 0, 0, mcs, mc2 - ms2, -mcs],
        [0, 0, 0, ms2, 2 * mcs, mc2],
    ])
    assert np.allclose(A[np.ix_(rows2, rows2)], paper2, atol=1e-12)
    # the order-2 rows use no other moments
    others = [i for i in range(system.size) if i not in rows2]
    assert np.allclose(A[np.ix_(rows2, others)], 0.0, atol=1e-12)


def test_example2_certified_sets_are_safe():
    """On the grid, every point the VP or the Cantelli bound certifies at a risk level has a
    true risk (exact, from the beta distribution function) at most that level, and the VP
    set contains the Cantelli set."""
    problem = load_scene(PROBLEMS / "contour_example2.yaml")
    levels = [0.05, 0.1, 0.2]
    result = risk_contours(problem, levels, resolution=120)
    assert result["true_risk_method"].startswith("exact")
    for level in levels:
        vp = result["vp"] <= level
        cantelli = result["cantelli"] <= level
        assert np.all(result["true_risk"][vp] <= level + 1e-12)
        assert np.all(result["true_risk"][cantelli] <= level + 1e-12)
        assert np.all(vp[cantelli])
        assert vp.sum() > cantelli.sum()  # VP is less conservative (Fig. RC1)


def test_example2_true_risk_is_the_beta_cdf():
    problem = load_scene(PROBLEMS / "contour_example2.yaml")
    result = risk_contours(problem, [0.1], resolution=15)
    gx, gy = result["grid"]
    from scipy import stats

    i, j = 7, 3
    x1, x2 = gx[i, j], gy[i, j]
    blob = problem.obstacles[0].p
    from riskplan.spec.expressions import evaluate

    a = evaluate(blob.tree, {"x1": x1, "x2": x2, "w": 0.0})
    expected = stats.beta(9, 0.5).cdf(-a / 0.1)
    assert result["true_risk"][i, j] == pytest.approx(expected, abs=1e-12)
