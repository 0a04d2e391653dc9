"""The moment compiler: plain data out, and exact moments that agree with Monte Carlo."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import ASSETS, PROBLEMS

from riskplan.compile import compile_problem
from riskplan.compile.centre import recentred
from riskplan.spec import load_problem, problem_from_text
from riskplan.verify.montecarlo import simulate


def _sample_moments(system, trajectories, k):
    """Sample values of every basis monomial at step k from simulated trajectories (states
    that are not angles are carried as deviations from the system's reference)."""
    states = trajectories[k]  # (N, n_states)
    columns = {}
    for j, s in enumerate(system.states):
        columns[s] = states[:, j] - (system.reference[k, j] if s in system.shifted else 0.0)
        if s in system.angle_states:
            columns[f"cos({s})"] = np.cos(states[:, j])
            columns[f"sin({s})"] = np.sin(states[:, j])
    values = np.ones((len(system.basis), states.shape[0]))
    for i, mono in enumerate(system.basis):
        for name, e in zip(system.aug_vars, mono):
            if e:
                values[i] *= columns[name] ** e
    return values


def _check_against_monte_carlo(path, controls, samples=200_000):
    problem = load_problem(path)
    system = recentred(compile_problem(problem), controls)
    exact = system.propagate(controls)
    _, traj = simulate(problem, controls, samples, seed=11, keep=samples)
    worst = 0.0
    for k in (problem.steps // 2, problem.steps):
        values = _sample_moments(system, traj, k)
        mean = values.mean(axis=1)
        se = values.std(axis=1) / math.sqrt(samples)
        z = np.abs(mean - exact[k]) / np.maximum(se, 1e-300)
        # Bonferroni over all comparisons: 5 standard errors keeps the family error tiny
        tight = se < 1e-15  # deterministic moments (the constant): exact agreement
        assert np.all(np.abs(mean - exact[k])[tight] < 1e-12)
        assert np.all(z[~tight] < 5.0), [(system.monomial_name(i), z[i]) for i in np.flatnonzero(z > 5)]
        worst = max(worst, float(z[~tight].max()))
    return system, worst


def test_underwater_moments_match_monte_carlo():
    controls = np.column_stack([np.linspace(0.8, 1.3, 10), np.linspace(0.2, 1.4, 10)])
    system, _ = _check_against_monte_carlo(PROBLEMS / "underwater_feasible.yaml", controls)
    assert system.size == 66  # every monomial of (x, y) up to degree 10


def test_mixed_trigonometric_moments_match_monte_carlo():
    controls = np.column_stack([np.linspace(1.0, -0.5, 6), np.linspace(0.5, -1.0, 6)])
    system, _ = _check_against_monte_carlo(ASSETS / "unicycle.yaml", controls)
    assert system.angle_states == ["theta"]
    assert "cos(theta)" in system.aug_vars and "sin(theta)" in system.aug_vars
    # s^2 is always reduced to 1 - c^2
    s = system.aug_vars.index("sin(theta)")
    assert max(m[s] for m in system.basis) == 1


def test_monte_carlo_check_can_fail():
    """The comparison above is not vacuous: a wrong control sequence is detected."""
    problem = load_problem(PROBLEMS / "underwater_feasible.yaml")
    system = compile_problem(problem)
    controls = np.column_stack([np.full(10, 1.0), np.full(10, 0.9)])
    wrong = system.propagate(controls + np.array([0.0, 0.02]))
    _, traj = simulate(problem, controls, 50_000, seed=3, keep=50_000)
    values = _sample_moments(system, traj, 10)
    z = np.abs(values.mean(axis=1) - wrong[10]) / np.maximum(values.std(axis=1) / math.sqrt(50_000), 1e-300)
    assert z[1:].max() > 5.0


def test_compiled_system_is_plain_data():
    system = compile_problem(load_problem(PROBLEMS / "underwater_feasible.yaml"))
    assert system.basis[0] == (0, 0) and system.m0[0] == 1.0
    for key in ("rows", "cols", "feats", "coefs"):
        assert isinstance(system.transition[key], np.ndarray)
    assert system.features[0] == (0,) * len(system.atoms)
    # the propagation map is linear in the moments with control-dependent coefficients
    u = np.array([1.1, 0.7])
    A = system.transition_matrix(u, 0)
    assert A.shape == (66, 66) and A[0, 0] == 1.0 and np.allclose(A[0, 1:], 0.0)
    names = {c.name for c in system.constraints}
    assert names == {"blob", "disk2", "disk3", "disk4", "goal"}
    goal = next(c for c in system.constraints if c.kind == "goal")
    assert goal.steps == [10]
    blob = next(c for c in system.constraints if c.name == "blob")
    assert blob.steps == list(range(1, 11)) and blob.mean.shape == (10, 66)


def test_initial_moments_are_exact():
    system = compile_problem(load_problem(PROBLEMS / "underwater_feasible.yaml"))
    # x0, y0 uniform on [-0.1, 0.1]: E[x^2] = 0.01/3, E[x^2 y^2] = (0.01/3)^2, E[x^10] = 0.1^10/11
    assert system.m0[system.index((2, 0))] == pytest.approx(0.01 / 3, rel=1e-14)
    assert system.m0[system.index((2, 2))] == pytest.approx((0.01 / 3) ** 2, rel=1e-14)
    assert system.m0[system.index((10, 0))] == pytest.approx(0.1**10 / 11, rel=1e-12)
    assert system.m0[system.index((1, 0))] == 0.0


EXAMPLE1 = """
name: example1
horizon: {steps: 1, dt: 1}
states: [x1, x2]
dynamics: {x1: x1, x2: x2}
initial:
  x1: {dist: uniform, low: -1, high: 1}
  x2: {dist: uniform, low: -1, high: 1}
parameters:
  w: {dist: uniform, low: 0.3, high: 0.4}
risk: 0.1
obstacles:
  - {name: disk, p: x1**2 + x2**2 - w**2}
"""


def test_example1_obstacle_moments():
    """Paper Example 1: E[p] = -37/300 + m20 + m02 and
    E[p^2] = 781/50000 - (37/150)(m20 + m02) + m40 + 2 m22 + m04, exactly."""
    system = compile_problem(problem_from_text(EXAMPLE1))
    disk = system.constraints[0]
    mean, second = disk.mean[0], disk.second[0]
    idx = system.index
    expected_mean = {(0, 0): -37 / 300, (2, 0): 1.0, (0, 2): 1.0}
    expected_second = {(0, 0): 781 / 50000, (2, 0): -37 / 150, (0, 2): -37 / 150,
                       (4, 0): 1.0, (2, 2): 2.0, (0, 4): 1.0}
    for mono, value in expected_mean.items():
        assert mean[idx(mono)] == pytest.approx(value, abs=1e-12)
    for mono, value in expected_second.items():
        assert second[idx(mono)] == pytest.approx(value, abs=1e-12)
    others = [i for i, m in enumerate(system.basis) if m not in expected_second]
    assert np.allclose(second[others], 0.0, atol=1e-12)
    # the paper prints truncated numbers: -0.123, 0.015 and -0.246
    assert mean[idx((0, 0))] == pytest.approx(-0.123, abs=1e-3)
    assert second[idx((0, 0))] == pytest.approx(0.015, abs=1e-3)
    assert second[idx((2, 0))] == pytest.approx(-0.246, abs=1e-3)


PERIODIC = """
name: periodic-controls
horizon: {steps: 4, dt: 0.25}
states: [x, y]
controls:
  v: {low: 0}
  h: {}
  g: {low: -1, high: 1}
noise:
  w: {dist: uniform, low: -0.1, high: 0.1}
dynamics:
  x: x + dt*v*cos(2*h + 0.3 + w) + dt*g
  y: y + dt*v*sin(2*h + 0.3 + w) + dt*sin(g)
initial:
  x: {dist: uniform, low: -0.1, high: 0.1}
  y: {dist: uniform, low: -0.1, high: 0.1}
goal: {p: (x - 1)**2 + y**2 - 0.1, risk: 0.2}
cost: {stage: v**2 + h**2 + g**2}
"""


def test_control_periods_and_wrapping_keep_the_moments():
    from riskplan.solve.search import wrap_periodic

    system = compile_problem(problem_from_text(PERIODIC))
    # h enters only through sin/cos(2h + c): period pi; v and g also enter outside sin/cos
    assert system.control_periods() == {1: pytest.approx(math.pi)}
    controls = np.column_stack([np.full(4, 0.8), np.array([0.4, 0.4 + 3 * math.pi, -2 * math.pi, 7.0]),
                                np.full(4, 0.5)])
    wrapped = wrap_periodic(system, controls)
    assert np.all(np.abs(wrapped[:, 1]) <= math.pi / 2 + 1e-12)
    assert np.allclose(wrapped[:, [0, 2]], controls[:, [0, 2]])
    assert np.allclose(system.propagate(wrapped), system.propagate(controls), rtol=1e-9, atol=1e-12)
    # a shift by anything but the period changes them (the check above can fail)
    shifted = controls + np.array([0.0, 1.0, 0.0])
    assert not np.allclose(system.propagate(shifted), system.propagate(controls), rtol=1e-6)


def test_shipped_angle_controls_are_periodic():
    periods = {}
    for name in ("underwater_feasible", "aerial", "ground_vehicle"):
        system = compile_problem(load_problem(PROBLEMS / f"{name}.yaml"))
        periods[name] = {system.controls[i]["name"]: p for i, p in system.control_periods().items()}
    assert periods["underwater_feasible"] == {"theta": pytest.approx(2 * math.pi)}
    assert periods["aerial"] == {"theta": pytest.approx(2 * math.pi), "phi": pytest.approx(2 * math.pi)}
    assert periods["ground_vehicle"] == {}  # u also enters theta's dynamics directly


def test_lognormal_heading_noise_moments_match_monte_carlo(tmp_path):
    """The issue's measurement: with wth lognormal(0, 1.5), 62 of 65 moments at k = 10 were
    more than 5 standard errors off (a Gauss-Hermite rule cannot resolve cos(w) there)."""
    text = (PROBLEMS / "underwater_feasible.yaml").read_text().replace(
        "wth: {dist: uniform, low: -0.1, high: 0.1}", "wth: {dist: lognormal, mu: 0, sigma: 1.5}")
    path = tmp_path / "lognormal.yaml"
    path.write_text(text)
    controls = np.column_stack([np.linspace(0.8, 1.3, 10), np.linspace(0.2, 1.4, 10)])
    _check_against_monte_carlo(path, controls)


def test_multiword_keys_are_made_unique_the_same_by_one_integer_or_by_their_bytes():
    from riskplan.compile import poly

    space = poly.Space(tuple(f"v{i}" for i in range(27)))   # four words
    rng = np.random.default_rng(8)
    for used, top in ((5, 12), (27, 3), (27, 200)):   # the last needs more than 62 bits
        exponents = np.zeros((3000, 27), dtype=np.int64)
        columns = rng.choice(27, used, replace=False)
        exponents[:, columns] = rng.integers(0, top + 1, (3000, used))
        exponents = np.vstack([exponents, exponents[:500]])   # repeated keys
        keys = space.pack(exponents)
        unique, inverse = poly._unique_rows(keys)
        assert (poly._one_word(keys) is None) == (top == 200)
        assert np.array_equal(unique[inverse], keys)   # every key maps to its own
        assert len(unique) == len({tuple(row) for row in keys.tolist()})
        unpacked = space.unpack(keys)
        assert all(np.array_equal(space.column(keys, i), unpacked[:, i]) for i in range(27))


def test_exponent_rows_are_made_unique_as_numpy_makes_them():
    from riskplan.compile.poly import unique_exponent_rows

    rng = np.random.default_rng(9)
    for shape, top in (((500, 4), 3), ((2000, 9), 40), ((300, 12), 200), ((50, 1), 7)):   # 12 x 8 bits: numpy's
        rows = rng.integers(0, top + 1, shape)
        rows = np.vstack([rows, rows[: shape[0] // 3]])
        unique, inverse = unique_exponent_rows(rows)
        expected, expected_inverse = np.unique(rows, axis=0, return_inverse=True)
        assert np.array_equal(unique, expected) and np.array_equal(inverse, expected_inverse.ravel())
