"""The Monte Carlo's compiled kernel: the same counts as the numpy path, to the sample."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ASSETS, PROBLEMS

from riskplan.spec import load_problem
from riskplan.spec.loader import load_text
from riskplan.spec.problem import from_document, planning_problem
from riskplan.verify import montecarlo, native

pytestmark = pytest.mark.skipif(native.compiler() is None, reason="no C compiler")


@pytest.fixture(autouse=True)
def _built_for_any_samples(monkeypatch):
    monkeypatch.setattr(native, "BUILD_FROM", 0)

#: every kind of node the expressions have: time and the step index, pi, division, a
#: negative and a zeroth power, sin and cos of sums, parameters in the obstacles, a moving
#: obstacle and one written as a long sum of monomials (Horner's scheme), a goal written as
#: one too (evaluated as written, as numpy does)
ODD = """
name: odd
horizon: {steps: 7, dt: 0.2}
states: [x, y, th]
controls:
  v: {low: 0, high: 2, guess: 1.0}
  om: {guess: 0.3}
noise:
  w: {dist: normal, mean: 0, std: 0.05}
  e: {dist: laplace, loc: 0, scale: 0.02}
dynamics:
  x: x + dt*(v + w)*cos(th) - 0.01*x**0
  y: y + dt*(v + w)*sin(th) + 0.001*t*k/(1 + dt)
  th: th + dt*om + e + 0.01*sin(pi*t)
initial:
  x: {dist: uniform, low: -0.1, high: 0.1}
  y: {dist: normal, mean: 0, std: 0.05}
  th: {dist: beta, a: 2, b: 3, low: -0.1, high: 0.1}
parameters:
  a: {dist: uniform, low: -0.05, high: 0.05}
  c: {dist: normal, mean: 0, std: 0.03}
risk: 0.2
obstacles:
  - name: mover
    p: (x - 0.2*t - 0.5 - c)**2 + (y - 0.1)**2 - 0.2**2
  - name: poly
    p: 0.3*x**3 - 0.2*x**2*y + 0.5*x*y**2 - y**3 + 0.1*x - 0.2*y + 0.4*x**2 - 0.05 + c
  - name: inverse
    p: (x - 1)**2*dt**(-1)/20 + (y - a)**2/0.3**2 - 0.45
goal: {p: x**2 - 2.4*x + 1.44 + y**2 - 0.16 + 0.01*x*y, risk: 0.5}
cost: {stage: v**2 + om**2}
"""


def _problem(text: str):
    return planning_problem(from_document(load_text(text, "<odd>")))


def _runs(problem, n: int, keep: int = 0, seed: int = 3, monkeypatch=None):
    controls = np.array([[u.guess if np.isscalar(u.guess) else 0.5 for u in problem.controls]] * problem.steps,
                        dtype=float) + 0.05 * np.arange(problem.steps)[:, None]
    out = []
    for mode in ("1", "0"):
        monkeypatch.setenv("RISKPLAN_NATIVE", mode)
        out.append(montecarlo.simulate(problem, controls, n, seed=seed, keep=keep, workers=1))
    return out


def _same(c, p):
    (a, kept_a), (b, kept_b) = c, p
    assert a.engine == "c" and b.engine == "numpy"
    for name in a.obstacle_hits:
        assert a.obstacle_hits[name].tolist() == b.obstacle_hits[name].tolist(), name
    assert (a.goal_reached, a.trajectory_hits) == (b.goal_reached, b.trajectory_hits)
    np.testing.assert_allclose(a.state_mean, b.state_mean, rtol=1e-12, atol=1e-13)
    np.testing.assert_allclose(a.state_std, b.state_std, rtol=1e-10, atol=1e-12)
    if kept_a is not None:
        assert np.array_equal(kept_a, kept_b)


@pytest.mark.parametrize("name", ["underwater_feasible.yaml", "aerial.yaml", "ground_vehicle.yaml"])
def test_the_shipped_problems_count_alike(name, monkeypatch):
    _same(*_runs(load_problem(PROBLEMS / name), 70_000, keep=3, monkeypatch=monkeypatch))


@pytest.mark.parametrize("path", ["long/integrator_far.yaml", "moments/moving_bimodal.yaml",
                                  "homotopy/unicycle_gap.yaml"])
def test_far_moving_and_bimodal_files_count_alike(path, monkeypatch):
    _same(*_runs(load_problem(ASSETS / path), 40_000, monkeypatch=monkeypatch))


def test_every_kind_of_expression_counts_alike(monkeypatch):
    problem = _problem(ODD)
    c, p = _runs(problem, 50_000, keep=70_000, monkeypatch=monkeypatch)
    _same(c, p)
    assert all(c[0].obstacle_hits[o].sum() > 0 for o in ("mover", "poly", "inverse"))
    assert 0 < c[0].goal_reached < 50_000


def test_noise_drawn_a_group_of_steps_at_a_time_counts_alike(monkeypatch):
    """Long horizons: the noise of a few steps per call, the state carried between calls."""
    monkeypatch.setattr(native, "GROUP_VALUES", 3 * 2 * 1000)
    _same(*_runs(_problem(ODD), 2_500, keep=10, monkeypatch=monkeypatch))


def test_the_library_is_built_once_and_found_in_the_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("RISKPLAN_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(native, "_LOADED", {})
    monkeypatch.setattr(native, "_TARGETS", {})
    problem = _problem(ODD.replace("0.45", "0.46"))
    assert native.kernel(problem) is not None
    built = list((tmp_path / "native").iterdir())
    assert len(built) == 1
    monkeypatch.setattr(native, "_LOADED", {})
    monkeypatch.setattr(native, "_TARGETS", {})
    monkeypatch.setattr(native, "_build", lambda *a: pytest.fail("built again"))
    assert native.kernel(problem) is not None


def test_without_a_working_compiler_numpy_runs_and_the_report_says_why(monkeypatch, tmp_path):
    from riskplan.verify.judge import judge

    monkeypatch.setenv("RISKPLAN_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(native, "_LOADED", {})
    monkeypatch.setattr(native, "_TARGETS", {})
    monkeypatch.setattr(native, "compiler", lambda: ["false"])
    problem = _problem(ODD.replace("0.45", "0.47"))
    counts, _ = montecarlo.simulate(problem, np.zeros((problem.steps, 2)), 1000, workers=1)
    assert counts.engine == "numpy"
    assert "could not build" in native.unavailable(problem)
    report = judge(problem, counts, {"status": "solved"}, 0, False)
    assert report["engine"] == "numpy"
    assert any("ran in numpy" in note for note in report["notes"])


def test_turned_off_it_says_nothing(monkeypatch):
    from riskplan.verify.judge import judge

    monkeypatch.setenv("RISKPLAN_NATIVE", "0")
    problem = _problem(ODD)
    counts, _ = montecarlo.simulate(problem, np.zeros((problem.steps, 2)), 1000, workers=1)
    assert counts.engine == "numpy" and native.unavailable(problem) == native.OFF
    assert not any("numpy" in note for note in judge(problem, counts, {"status": "solved"}, 0, False)["notes"])


def test_built_only_for_many_samples_but_found_in_the_cache_for_few(monkeypatch, tmp_path):
    monkeypatch.setenv("RISKPLAN_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(native, "_LOADED", {})
    monkeypatch.setattr(native, "_TARGETS", {})
    monkeypatch.setattr(native, "BUILD_FROM", 10_000)
    problem = _problem(ODD.replace("0.45", "0.48"))
    controls = np.zeros((problem.steps, 2))
    few, _ = montecarlo.simulate(problem, controls, 5_000, workers=1)
    assert few.engine == "numpy" and native.unavailable(problem) == native.NOT_BUILT
    assert not (tmp_path / "native").exists()
    many, _ = montecarlo.simulate(problem, controls, 10_000, workers=1)
    assert many.engine == "c"
    monkeypatch.setattr(native, "_LOADED", {})
    monkeypatch.setattr(native, "_TARGETS", {})
    again, _ = montecarlo.simulate(problem, controls, 5_000, workers=1)
    assert again.engine == "c"


def test_parallel_workers_give_the_same_counts(monkeypatch):
    problem = load_problem(PROBLEMS / "underwater_feasible.yaml")
    controls = np.full((problem.steps, 2), 0.9)
    one, _ = montecarlo.simulate(problem, controls, 150_000, seed=5, workers=1)
    two, _ = montecarlo.simulate(problem, controls, 150_000, seed=5, workers=2)
    assert one.engine == two.engine == "c"
    for name, hits in one.obstacle_hits.items():
        assert hits.tolist() == two.obstacle_hits[name].tolist()
    assert (one.goal_reached, one.trajectory_hits) == (two.goal_reached, two.trajectory_hits)


def _compiled_values(program_lines: list[str], values: list[str], names: list[str], tmp_path):
    """A C function of ``names`` that writes ``values``, built as the kernel is."""
    import ctypes

    lines = ["#include <math.h>", "#include <stdint.h>",
             "void values(int64_t n, const double *restrict in, double *restrict out) {",
             "  for (int64_t i = 0; i < n; i++) {"]
    lines += [f"    const double v{j} = in[{j} * n + i];" for j in range(len(names))]
    lines += [f"    {line}" for line in program_lines]
    lines += [f"    out[{j} * n + i] = {value};" for j, value in enumerate(values)]
    lines += ["  }", "}", ""]
    path = tmp_path / "values.so"
    native._build("\n".join(lines), native.compiler(), path)
    function = ctypes.CDLL(str(path)).values
    function.argtypes = [ctypes.c_int64, ctypes.c_void_p, ctypes.c_void_p]

    def run(env: dict, n: int) -> np.ndarray:
        inputs = np.ascontiguousarray([env[name] for name in names], dtype=float)
        out = np.empty((len(values), n))
        function(n, inputs.ctypes.data, out.ctypes.data)
        return out

    return run


def test_the_c_program_computes_numpys_values_to_the_bit(tmp_path):
    """The kernel's arithmetic, operation by operation: obstacles by the same Horner scheme,
    other trees as written (powers by squaring, sin and cos, division by numbers), on values
    far from the origin and near it."""
    from riskplan.spec.expressions import evaluate, parse
    from riskplan.verify.kernels import evaluator

    names = ["x", "y", "z"]
    rng = np.random.default_rng(4)
    terms = " ".join(f"{rng.normal():+.7f}*x**{int(rng.integers(0, 5))}*y**{int(rng.integers(0, 4))}"
                     f"*z**{int(rng.integers(0, 3))}" for _ in range(14))
    obstacles = [terms + " - 0.3", "(x - 3000.5)**2/0.3**2 + (y + 799.9)**2 - 1", "x**3*y - 2*x*y**2 + z**5 + 0.1*x"]
    written = ["x + 0.1*(y + z)*cos(z + 0.2) - 0.01*x**0", "y**7*z**(-2)*0.5 + sin(x*y)/(1 + 0.1**2)",
               "-(x - 1)**2*(y + 2)**3 + x**11"]
    program = native._Program({n: f"v{j}" for j, n in enumerate(names)}, "e")
    values = [program.obstacle(parse(t, names)) for t in obstacles] + [program.tree(parse(t, names)) for t in written]
    run = _compiled_values(program.lines, values, names, tmp_path)
    for shift in (0.0, 3000.0):
        n = 5000
        env = {"x": shift + rng.uniform(-2, 2, n), "y": rng.uniform(-2, 2, n) - shift / 4, "z": rng.uniform(0.5, 2, n)}
        got = run(env, n)
        want = [evaluator(parse(t, names))(env) for t in obstacles]
        want += [evaluate(parse(t, names), env, np.sin, np.cos) for t in written]
        for row, expected, text in zip(got, want, obstacles + written):
            assert np.array_equal(row, np.broadcast_to(expected, (n,))), text
