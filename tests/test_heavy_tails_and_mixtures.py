"""Student t noise (heavy tails: moments of order df and above are infinite) and mixtures
(bimodal uncertainty): exact moments against independent references and Monte Carlo, the
compiler's refusal of an infinite moment, and plans that Monte Carlo confirms."""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest
from conftest import ASSETS, PROBLEMS, assert_confirmed
from shifting import shift_problem
from test_compile import _check_against_monte_carlo

from riskplan import api
from riskplan import distributions as d
from riskplan.compile import compile_problem
from riskplan.compile.centre import nominal_trajectory
from riskplan.moments import STUDENT_TOLERANCE, _student_mixed, student_absolute_moment
from riskplan.spec import problem_from_text

MOMENTS = ASSETS / "moments"


def _student_reference(df: float, j: int, beta: float) -> complex:
    """E[T^j e^{i beta T}] = (-i)^j phi^(j)(beta) from the characteristic function in closed
    form, phi(s) = (sqrt(df) s)^(df/2) K_{df/2}(sqrt(df) s) / (Gamma(df/2) 2^(df/2 - 1)),
    differentiated by mpmath at 30 digits (s > 0)."""
    with mp.workdps(30):
        nu = mp.mpf(df)

        def phi(s):
            z = mp.sqrt(nu) * s
            return z ** (nu / 2) * mp.besselk(nu / 2, z) / (mp.gamma(nu / 2) * 2 ** (nu / 2 - 1))

        return complex((-1j) ** j * complex(mp.diff(phi, mp.mpf(beta), j)))


@pytest.mark.parametrize("df,j,beta", [
    (2.5, 2, 0.1), (3.0, 1, 0.01), (3.0, 2, 1.0), (4.5, 4, 0.01), (5.0, 4, 3.0), (9.0, 6, 0.3),
    (12.0, 5, 1.0), (30.0, 3, 0.001), (200.0, 6, 0.1),
])
def test_student_trigonometric_moments_match_the_characteristic_function(df, j, beta):
    """Also next to the tail order (j = df - 1/2, df - 1), where the density's algebraic tail
    made scipy's Fourier quadrature (QAWF) wrong by 1e-6 of E[|T|^j]."""
    value = _student_mixed(df, j, beta)
    assert abs(value - _student_reference(df, j, beta)) <= STUDENT_TOLERANCE * student_absolute_moment(df, j) / 10


def test_student_raw_moments_and_limit():
    t = d.StudentT(5.0, 0.2, 0.5)
    assert t.moment_limit == 5 and d.StudentT(4.5).moment_limit == 5
    assert d.StudentT(5.0).raw_moment(4) == pytest.approx(25.0, rel=1e-15)   # 3 df^2 / ((df-2)(df-4))
    assert t.raw_moment(1) == pytest.approx(0.2) and t.std == pytest.approx(0.5 * math.sqrt(5 / 3))
    assert t.central_moment(4) == pytest.approx(25.0 * 0.5**4)
    for ask in (lambda: t.raw_moment(5), lambda: t.mixed_moment(5, 0.3), lambda: t.central_moment(6)):
        with pytest.raises(d.MomentUndefined):
            ask()


def test_mixture_moments_far_from_the_origin():
    """Central moments about the mixture's mean from the components' own: exact where the
    raw moments of a UTM coordinate (3.55e5, spread 0.01) would cancel every digit."""
    near = d.Mixture((0.25, 0.75), (d.Normal(0.1, 0.01), d.Uniform(0.25, 0.35)))
    far = d.Mixture((0.25, 0.75), (d.Normal(355000.1, 0.01), d.Uniform(355000.25, 355000.35)))
    assert far.mean - 355000.0 == pytest.approx(near.mean, abs=1e-9)
    for p in range(2, 9):
        assert far.central_moment(p) == pytest.approx(near.central_moment(p), rel=1e-9)
    samples = near.sample(np.random.default_rng(3), 400_000)
    for p in (2, 3, 4):
        centred = (samples - near.mean) ** p
        assert abs(centred.mean() - near.central_moment(p)) < 5 * centred.std() / math.sqrt(len(samples))


def test_mixture_samples_each_component_by_its_weight():
    mix = d.Mixture((0.2, 0.8), (d.Constant(-1.0), d.Constant(1.0)))
    a = mix.sample(np.random.default_rng(5), 100_000)
    b = mix.sample(np.random.default_rng(5), 100_000)
    assert np.array_equal(a, b)
    assert abs(np.mean(a < 0) - 0.2) < 5 * math.sqrt(0.2 * 0.8 / len(a))
    assert mix.moment_limit is None
    assert d.Mixture((0.5, 0.5), (d.Normal(0, 1), d.StudentT(7.0))).moment_limit == 7


def test_compiled_moments_with_student_and_mixture_noise_match_monte_carlo(tmp_path):
    """underwater_feasible with Student t speed noise (df 25: its moments to degree 10 and
    their variances exist), a bimodal heading noise inside cos/sin and a bimodal initial x."""
    text = (PROBLEMS / "underwater_feasible.yaml").read_text()
    text = text.replace("wv: {dist: uniform, low: -0.1, high: 0.1}", "wv: {dist: student_t, df: 25, scale: 0.08}")
    text = text.replace("wth: {dist: uniform, low: -0.1, high: 0.1}",
                        "wth: {dist: mixture, weights: [0.3, 0.7], components: "
                        "[{dist: normal, mean: -0.15, std: 0.03}, {dist: uniform, low: 0.0, high: 0.1}]}")
    text = text.replace("  x: {dist: uniform, low: -0.1, high: 0.1}",
                        "  x: {dist: mixture, weights: [0.5, 0.5], components: "
                        "[{dist: normal, mean: -0.08, std: 0.02}, {dist: normal, mean: 0.08, std: 0.02}]}")
    assert text.count("mixture") == 2 and "student_t" in text
    path = tmp_path / "heavy.yaml"
    path.write_text(text)
    controls = np.column_stack([np.linspace(0.8, 1.3, 10), np.linspace(0.2, 1.4, 10)])
    _check_against_monte_carlo(path, controls)


def test_a_heading_with_student_and_mixture_noise_matches_monte_carlo(tmp_path):
    """The compiler's test unicycle with a Student t turn rate inside cos/sin of the heading
    (its polynomial-trigonometric moments E[w^p cos^a sin^b]) and a bimodal heading start."""
    text = (ASSETS / "unicycle.yaml").read_text()
    text = text.replace("wth: {dist: beta, a: 1, b: 3}", "wth: {dist: student_t, df: 30, loc: 0.3, scale: 0.4}")
    text = text.replace("theta: {dist: uniform, low: pi/3 - 0.1, high: pi/3 + 0.1}",
                        "theta: {dist: mixture, weights: [0.4, 0.6], components: "
                        "[{dist: normal, mean: pi/3 - 0.2, std: 0.05}, {dist: normal, mean: pi/3 + 0.2, std: 0.05}]}")
    assert "student_t" in text and "mixture" in text
    path = tmp_path / "unicycle_heavy.yaml"
    path.write_text(text)
    controls = np.column_stack([np.linspace(1.0, -0.5, 6), np.linspace(0.5, -1.0, 6)])
    _check_against_monte_carlo(path, controls)


def _order_of(text: str) -> dict[str, int]:
    system = compile_problem(problem_from_text(text))
    return {c.name: c.order for c in system.constraints}


def test_order_auto_says_which_moment_kept_it_lower(cli):
    system = compile_problem(problem_from_text((MOMENTS / "heavy_gust.yaml").read_text()))
    assert len(system.notes) == 1
    assert system.notes[0].startswith("order auto took post 4, goal 4 moments of q: order 6 needs E[g")
    assert "infinite for noise 'g" in system.notes[0] and "student_t(df=9" in system.notes[0]
    result = cli("check", MOMENTS / "heavy_gust.yaml")
    assert result.code == 0 and "note: order auto took post 4, goal 4" in " ".join(result.stderr.split())
    assert "post 4, goal 4" in result.stdout and "warning" not in result.stderr
    solution = api.solve(api.load_problem(MOMENTS / "heavy_gust.yaml"))
    assert solution.notes == system.notes and solution.document["notes"] == system.notes
    assert not compile_problem(problem_from_text((MOMENTS / "bimodal_lane.yaml").read_text())).notes


def test_order_auto_says_when_the_budget_kept_it_lower():
    """A unicycle's order 4 needs more moments than order auto's budget: the note says so and
    how to ask for them; asked for in the file, the order is taken and nothing is noted."""
    text = (ASSETS / "homotopy" / "unicycle_ellipse.yaml").read_text()
    system = compile_problem(problem_from_text(text))
    assert system.notes == ["order auto took ellipse 2, goal 2 moments of q: order 4 needs more than 250 "
                            "moments, order auto's budget (order: 4 in the file carries them)"]
    four = compile_problem(problem_from_text(text.replace("risk: 0.05\n", "risk: 0.05\nbound: moments\norder: 4\n")))
    assert {c.order for c in four.constraints} == {4} and not four.notes


def test_order_auto_takes_the_highest_order_whose_moments_exist():
    """q is quadratic in the position, which is linear in the gusts: E[q^j] needs E[g^(2j)].
    With df 9 that is order 4 (E[g^8]); the same file with normal gusts takes order 8."""
    text = (MOMENTS / "heavy_gust.yaml").read_text()
    assert _order_of(text) == {"post": 4, "goal": 4}
    normal = text.replace("{dist: student_t, df: 9, scale: 0.015}", "{dist: normal, std: 0.015}")
    assert _order_of(normal) == {"post": 8, "goal": 8}
    assert _order_of(text.replace("df: 9", "df: 13")) == {"post": 6, "goal": 6}


def _solve(text: str, name: str):
    problem = api.parse_problem(text, name)
    return problem, api.solve(problem)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["heavy_gust.yaml", "bimodal_lane.yaml"])
def test_heavy_tailed_and_bimodal_plans_are_confirmed_and_move_with_the_map(name):
    """Solved with default options, confirmed by Monte Carlo, and the same plan 512 km /
    4,100 km out (the parameters stay where they are: the obstacle's offset is relative)."""
    text = (MOMENTS / name).read_text()
    problem, here = _solve(text, name)
    assert here.solved, here.message
    assert_confirmed(problem, here.controls, samples=20_000)
    _, far = _solve(shift_problem(text, {"x": 512000.0, "y": 4100000.0}), "far_" + name)
    assert far.solved, far.message
    assert far.objective == pytest.approx(here.objective, rel=1e-3)


@pytest.mark.slow
def test_the_bimodal_pedestrian_is_passed_between_its_modes_where_two_moments_see_no_plan():
    """The pedestrian is 0.45 m left or right of the lane: E[q] and E[q^2] cannot tell the gap
    between the modes from the pedestrian (VP and Cantelli: no plan), eight moments can."""
    text = (MOMENTS / "bimodal_lane.yaml").read_text()
    problem, moments = _solve(text, "bimodal_lane.yaml")
    assert moments.solved and moments.document["bound_check"]["pedestrian"]["order"] == 8
    path = nominal_trajectory(compile_problem(problem), moments.controls)
    assert np.max(np.abs(path[:, 1])) < 0.1      # straight down the lane, between the two modes
    for bound in ("vp", "cantelli"):
        assert api.solve(problem, bound=bound).status.value == "infeasible"


WALL = """
name: wall
horizon: {steps: 1, dt: 1}
states: [x]
controls: {u: {guess: 2}}
initial: {x: {dist: constant, value: 0}}
parameters: {w: DIST}
risk: 0.01
dynamics: {x: x + u}
obstacles:
  - {name: wall, p: x - w}
cost: {stage: u**2}
"""


@pytest.mark.parametrize("dist,order", [
    ("{dist: student_t, df: 3.5, scale: 0.1}", None),    # E[w^4] infinite: two moments
    ("{dist: student_t, df: 5, scale: 0.1}", 4),
    ("{dist: student_t, df: 30, scale: 0.1}", 8),
    ("{dist: mixture, weights: [0.97, 0.03], components: [{dist: normal, std: 0.1}, "
     "{dist: normal, mean: 1, std: 0.05}]}", 8),
    ("{dist: mixture, weights: [0.5, 0.5], components: [{dist: uniform, low: -1, high: -0.8}, "
     "{dist: uniform, low: 0.8, high: 1}]}", 8),
    # two atoms: the Hankel matrix of E[q^j] is singular beyond two moments
    ("{dist: mixture, weights: [0.995, 0.005], components: [{dist: constant, value: 0}, "
     "{dist: constant, value: 1}]}", None),
], ids=["t-df3.5", "t-df5", "t-df30", "rare-mode", "two-uniforms", "two-atoms"])
def test_a_wall_behind_heavy_tailed_bimodal_or_discrete_uncertainty_is_certified_soundly(dist, order):
    """x = u must stay clear of a wall at w: the true risk Prob(w >= u) is exact from w's
    distribution function, so soundness is checked without sampling."""
    problem = api.parse_problem(WALL.replace("DIST", dist), "wall.yaml")
    solution = api.solve(problem)
    assert solution.solved, solution.message
    check = solution.document["bound_check"]["wall"]
    assert check.get("order") == order and check["upper"] <= 0.01
    true_risk = 1.0 - float(problem.parameters["w"].cdf(solution.controls[0, 0]))
    assert true_risk <= 0.01
