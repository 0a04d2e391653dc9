"""Small trigonometric moments to their own accuracy, and error bounds that cover them.

E[sin(f w)^8] of a noise with f w small is a sum of O(1) exponentials that cancels to 1e-24;
as such it was 3e7 times off. The series about the mean gets it to its own rounding, and
every moment the compiler uses comes with an error bound (the certification perturbs the
transition's coefficients by those bounds). Reference values: 50-digit quadrature."""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest

from riskplan import distributions as d
from riskplan.api import parse_problem
from riskplan.compile import compile_problem
from riskplan.compile.groups import coefficient_accuracy
from riskplan.distributions.base import MOMENT_ACCURACY
from riskplan.moments import absolute_moment_bound, trig_moment_with_error

HALF_PI = 1.5707963267948966

#: (distribution, its density in mpmath, the points the quadrature splits at)
CASES = [
    (d.Uniform(-0.1, 0.1), lambda w: mp.mpf(5), [-0.1, 0, 0.1]),
    (d.Uniform(0.2, 0.4), lambda w: mp.mpf(5), [0.2, 0.3, 0.4]),
    (d.Normal(0.0, 0.1), lambda w: mp.npdf(w, 0, 0.1), [-mp.inf, 0, mp.inf]),
    (d.Normal(HALF_PI, 0.02), lambda w: mp.npdf(w, HALF_PI, 0.02), [-mp.inf, HALF_PI, mp.inf]),
    (d.Laplace(0.0, 0.05), lambda w: mp.exp(-abs(w) / 0.05) / 0.1, [-mp.inf, 0, mp.inf]),
    (d.Beta(2, 3, -0.05, 0.1), lambda w: 12 * ((w + 0.05) / 0.15) * (1 - (w + 0.05) / 0.15) ** 2 / 0.15,
     [-0.05, 0.0, 0.1]),
    (d.Mixture((0.4, 0.6), (d.Normal(-0.03, 0.01), d.Normal(0.05, 0.02))),
     lambda w: 0.4 * mp.npdf(w, -0.03, 0.01) + 0.6 * mp.npdf(w, 0.05, 0.02), [-mp.inf, 0, mp.inf]),
]
TERMS = [(0, 0, 2), (0, 0, 8), (1, 2, 6), (0, 8, 0), (2, 3, 5), (1, 0, 1), (3, 0, 0)]


def _reference(density, points, f, power, a, b):
    with mp.workdps(50):
        return mp.quad(lambda w: w**power * mp.cos(f * w) ** a * mp.sin(f * w) ** b * density(w), points)


@pytest.mark.parametrize("case", range(len(CASES)), ids=[c[0].describe() for c in CASES])
def test_every_moment_is_within_its_error_bound(case):
    dist, density, points = CASES[case]
    for f in (0.015, 0.15, 1.0, 3.0):
        for power, a, b in TERMS:
            value, error = trig_moment_with_error(dist, power, [(f, a, b)])
            exact = _reference(density, points, f, power, a, b)
            assert abs(value - exact) <= error, (f, power, a, b, value, float(exact), error)
            # and the bound is no more than the stated accuracy against E[|w|^p]
            stated = dist.moment_accuracy(power, bool(a or b)) * absolute_moment_bound(dist, power)
            assert error <= stated * (1 + 1e-12)


def test_a_small_moment_is_accurate_against_itself():
    """E[sin(0.015 w)^8] for w uniform on +-0.1: 2.8e-24, which the sum of exponentials alone
    missed by 9e-17; E[cos(theta)^8 ...] about a heading near pi/2 likewise."""
    dist, density, points = CASES[0]
    value, error = trig_moment_with_error(dist, 0, [(0.015, 0, 8)])
    exact = _reference(density, points, 0.015, 0, 0, 8)
    assert abs(value / float(exact) - 1) < 1e-12
    assert error < 1e-12 * float(exact)
    dist, density, points = CASES[3]
    value, _ = trig_moment_with_error(dist, 0, [(1.0, 8, 0)])
    exact = _reference(density, points, 1.0, 0, 8, 0)
    assert abs(value / float(exact) - 1) < 1e-12


@pytest.mark.parametrize("dist", [d.StudentT(7.0, 0.0, 0.1), d.LogNormal(0.5, 0.8)], ids=lambda x: x.describe())
def test_where_no_series_converges_the_stated_accuracy_is_the_bound(dist):
    """A Student t has no moments past its degrees of freedom and a lognormal's series
    diverges: the sum of exponentials, with the stated accuracy against E[|w|^p]."""
    value, error = trig_moment_with_error(dist, 1, [(0.3, 2, 2)])
    assert error == pytest.approx(dist.moment_accuracy(1, True) * absolute_moment_bound(dist, 1))
    assert math.isfinite(value)


def test_closed_form_central_moments_within_their_stated_accuracy():
    for dist in (d.Uniform(4.9, 5.1), d.Normal(1.0, 0.013), d.Laplace(-2.0, 3.0)):
        half = mp.mpf(5.1) - mp.mpf(4.9)
        for p in range(2, 101, 2):
            with mp.workdps(60):
                if isinstance(dist, d.Uniform):
                    exact = (half / 2) ** p / (p + 1)
                elif isinstance(dist, d.Normal):
                    exact = mp.mpf(0.013) ** p * mp.fac2(p - 1)
                else:
                    exact = mp.factorial(p) * mp.mpf(3.0) ** p
                assert abs(dist.central_moment(p) / exact - 1) <= dist.central_accuracy(p)
    # centred at 0, the raw moments are those and state the same accuracy
    for dist, exact in ((d.Uniform(-0.3, 0.3), lambda p: mp.mpf(0.3) ** p / (p + 1)),
                        (d.Normal(0.0, 0.013), lambda p: mp.mpf(0.013) ** p * mp.fac2(p - 1)),
                        (d.Laplace(0.0, 3.0), lambda p: mp.factorial(p) * mp.mpf(3.0) ** p)):
        for p in range(2, 101, 2):
            with mp.workdps(60):
                assert abs(dist.raw_moment(p) / exact(p) - 1) <= dist.moment_accuracy(p, False)
            assert dist.moment_accuracy(p, False) < 1e-13
        assert dist.moment_accuracy(2, True) == MOMENT_ACCURACY   # with cos/sin: the sum of exponentials'


UNICYCLE = """
name: small-heading
horizon: {steps: 4, dt: 0.15}
states: [x, y, theta]
controls:
  v: {low: 0, high: 2, guess: 0.8}
  omega: {low: -2, high: 2, guess: 0.1}
noise:
  wv: {dist: laplace, loc: 0, scale: 0.05}
  wom: {dist: uniform, low: -0.1, high: 0.1}
dynamics:
  x: x + dt*(v + wv)*cos(theta)
  y: y + dt*(v + wv)*sin(theta)
  theta: theta + dt*(omega + wom)
initial:
  x: {dist: normal, mean: 0, std: 0.02}
  y: {dist: normal, mean: 0, std: 0.02}
  theta: {dist: normal, mean: 0, std: 0.02}
obstacles:
  - {name: post, p: (x - 1.2)**2 + y**2 - 0.2**2, risk: 0.01}
goal: {p: (x - 2.4)**2 + y**2 - 0.3**2, risk: 0.1}
bound: moments
order: 4
cost: {stage: v**2 + 0.5*omega**2}
"""


def test_initial_heading_moments_accurate_against_themselves():
    """The compiled initial moments of a heading with spread 0.02 (its powers, cos and sin:
    the basis keeps sin to the power 0 or 1), each to 1e-12 of itself."""
    system = compile_problem(parse_problem(UNICYCLE, "small_heading.yaml"))
    names = system.aug_vars
    t, c, s = names.index("theta"), names.index("cos(theta)"), names.index("sin(theta)")
    others = [i for i in range(len(names)) if i not in (t, c, s)]
    density = lambda w: mp.npdf(w, 0, 0.02)  # noqa: E731
    checked = 0
    for row, mono in enumerate(system.basis):
        if any(mono[i] for i in others) or not (mono[t] + mono[s]) % 2 == 0 or sum(mono) < 2:
            continue   # odd in theta: 0 by symmetry
        exact = _reference(density, [-mp.inf, 0, mp.inf], 1.0, mono[t], mono[c], mono[s])
        assert abs(system.m0[row] / float(exact) - 1) < 1e-12, (mono, system.m0[row], float(exact))
        checked += 1
    assert checked >= 6


def test_the_transition_error_bounds_cover_its_noise_moments(monkeypatch):
    """Compiled once with the noise moments as computed and once with them to 50 digits
    (rounded once): every transition coefficient moves by less than its error bound."""
    import riskplan.compile.closure as closure
    from riskplan.compile.system import _closed

    problem = parse_problem(UNICYCLE, "small_heading.yaml")
    _, _, (basis, _, computed), _, _ = _closed(problem, 10**6, True, None)
    densities = {"wv": (lambda w: mp.exp(-abs(w) / 0.05) / 0.1, [-mp.inf, 0, mp.inf]),
                 "wom": (lambda w: mp.mpf(5), [-0.1, 0, 0.1])}
    names = {id(dist): name for name, dist in problem.noise.items()}

    def exact(dist, power, trig):
        density, points = densities[names[id(dist)]]
        with mp.workdps(50):
            value = mp.quad(lambda w: w**power * mp.fprod(mp.cos(f * w) ** a * mp.sin(f * w) ** b
                                                         for f, a, b in trig) * density(w), points)
        return float(value), 0.0

    accuracy = coefficient_accuracy(computed, MOMENT_ACCURACY) * np.abs(computed["coefs"])
    monkeypatch.setattr(closure, "trig_moment_with_error", exact)
    _, _, (basis2, _, reference), _, _ = _closed(problem, 10**6, True, None)
    assert basis2 == basis and np.array_equal(computed["rows"], reference["rows"])
    moved = np.abs(computed["coefs"] - reference["coefs"])
    assert np.all(moved <= accuracy), float(np.max(moved / accuracy))
    assert np.any(computed["errs"] > 0) and np.all(computed["mags"] >= np.abs(computed["coefs"]) * (1 - 1e-12))


def test_a_moment_known_only_against_e_w_p_adds_its_error():
    """A Student t's small trigonometric moment (no series: its moments end at df) is accurate
    against E[|w|^p] only; a coefficient made of it is granted more than the stated relative
    accuracy, and one made of a series moment is not."""
    t, uniform = d.StudentT(9.0, 0.0, 0.1), d.Uniform(-0.1, 0.1)
    (vt, et), (vu, eu) = (trig_moment_with_error(x, 0, [(0.015, 0, 6)]) for x in (t, uniform))
    assert et > 1e3 * MOMENT_ACCURACY * abs(vt) and eu < MOMENT_ACCURACY * abs(vu)
    transition = {"coefs": np.array([2 * vt, 2 * vu]), "mags": np.abs([2 * vt, 2 * vu]),
                  "errs": np.array([2 * et, 2 * eu])}
    accuracy = coefficient_accuracy(transition, MOMENT_ACCURACY)
    assert accuracy[0] * abs(2 * vt) >= 2 * et
    assert accuracy[1] == pytest.approx(MOMENT_ACCURACY)


def test_the_parts_noise_errors_count_where_they_cancel():
    """A coefficient summed from parts that cancel (1e-6 from parts of size 1) is known only to
    the noise moments' errors in those parts plus the sums' rounding; it was granted the
    stated accuracy of the coefficient itself and the rounding alone (1.8e-15 where the parts
    carry 1e-14). On a compiled heading every coefficient's bound covers its parts' errors."""
    from riskplan.compile.groups import COEFFICIENT_ROUNDING
    from riskplan.compile.system import _closed

    transition = {"coefs": np.array([1e-6, 0.5]), "mags": np.array([1.0, 0.5]),
                  "errs": np.array([MOMENT_ACCURACY, 0.5 * MOMENT_ACCURACY])}
    accuracy = coefficient_accuracy(transition, MOMENT_ACCURACY) * transition["coefs"]
    assert accuracy[0] >= MOMENT_ACCURACY + COEFFICIENT_ROUNDING
    assert accuracy[1] == pytest.approx(0.5 * MOMENT_ACCURACY + COEFFICIENT_ROUNDING * 0.5)
    problem = parse_problem(UNICYCLE, "small_heading.yaml")
    _, _, (_, _, computed), _, _ = _closed(problem, 10**6, True, None)
    bound = coefficient_accuracy(computed, MOMENT_ACCURACY) * np.abs(computed["coefs"])
    assert np.all(bound >= (computed["errs"] + COEFFICIENT_ROUNDING * computed["mags"]) * (1 - 1e-12))


def test_a_narrow_uniform_far_from_zero_keeps_its_raw_moments():
    """(b^(p+1) - a^(p+1)) / ((p+1)(b-a)) on [1000, 1000.1] lost 7e-14 of E[w^2], past the
    stated 1e-14; from the mean and half-width nothing cancels."""
    for low, high in ((1000.0, 1000.1), (-1000.1, -1000.0), (0.9, 1.1), (-0.3, 0.5)):
        dist = d.Uniform(low, high)
        for p in range(13):
            with mp.workdps(50):
                exact = (mp.mpf(high) ** (p + 1) - mp.mpf(low) ** (p + 1)) / ((p + 1) * (mp.mpf(high) - mp.mpf(low)))
            assert abs(dist.raw_moment(p) - float(exact)) <= dist.moment_accuracy(p, False) * abs(float(exact))


def test_raw_moments_across_zero_within_their_stated_accuracy():
    """A beta on [-0.05, 0.1] and a gamma shifted to -1: the binomial sum from the lower end
    cancels (3.3e-13 of E[|w|^12] for the beta in floating point, 33 times the stated
    accuracy); summed in fractions it is rounded once."""
    with mp.workdps(50):
        beta, lo, width = d.Beta(2, 3, -0.05, 0.1), mp.mpf(-0.05), mp.mpf(0.1) - mp.mpf(-0.05)
        gamma, loc, scale = d.Gamma(2.5, 0.3, -1.0), mp.mpf(-1.0), mp.mpf(0.3)
        for p in range(1, 16):
            exact_beta = mp.fsum(mp.binomial(p, k) * lo ** (p - k) * width**k * mp.beta(2 + k, 3) / mp.beta(2, 3)
                                 for k in range(p + 1))
            exact_gamma = mp.fsum(mp.binomial(p, k) * loc ** (p - k) * scale**k * mp.rf(2.5, k) for k in range(p + 1))
            for dist, exact in ((beta, exact_beta), (gamma, exact_gamma)):
                assert abs(dist.raw_moment(p) - exact) <= 4 * 2.0**-53 * abs(exact), (dist.describe(), p)


@pytest.mark.parametrize("params", [(0.0, 1.0, -0.5, 2.0), (0.02, 0.05, -0.1, 0.2), (-0.3, 0.2, -1.0, 0.1)])
def test_truncated_normal_moments_within_their_stated_accuracy(params):
    """The standard moments' recurrence cancels in floating point (2.7 times the stated
    accuracy at E[w^12] on [-0.5, 2]); from 40 digits, rounded once."""
    mean, std, low, high = params
    dist = d.TruncNormal(mean, std, low, high)
    density = lambda w: mp.npdf(w, mean, std)  # noqa: E731
    points = [low, 0.0, high] if low < 0 < high else [low, high]
    with mp.workdps(40):
        mass = mp.ncdf(high, mean, std) - mp.ncdf(low, mean, std)
        centre = mp.quad(lambda w: w * density(w), points) / mass
        for p in range(1, 13):
            raw = mp.quad(lambda w: w**p * density(w), points) / mass
            size = mp.quad(lambda w: abs(w) ** p * density(w), points) / mass
            central = mp.quad(lambda w: (w - centre) ** p * density(w), points) / mass
            spread = mp.quad(lambda w: abs(w - centre) ** p * density(w), points) / mass
            assert abs(dist.raw_moment(p) - raw) <= dist.moment_accuracy(p, False) * size
            assert abs(dist.central_moment(p) - central) <= dist.central_accuracy(p) * spread


def test_the_absolute_moment_bound_bounds():
    """E[|w|^p] bounded from above, odd p included: a Student t next to its tail (Cauchy-Schwarz
    would need the infinite E[|w|^(p+1)]), a mixture, a normal off 0."""
    t_density = lambda x: (mp.gamma(2.75) / (mp.sqrt(4.5 * mp.pi) * mp.gamma(2.25))  # noqa: E731
                           * (1 + ((x - 0.3) / 0.2) ** 2 / 4.5) ** -2.75 / 0.2)
    cases = [(d.StudentT(4.5, 0.3, 0.2), t_density, [-mp.inf, 0, 0.3, mp.inf]),
             (d.Mixture((0.4, 0.6), (d.Normal(-1.0, 0.1), d.Uniform(0.5, 1.0))),
              lambda x: 0.4 * mp.npdf(x, -1.0, 0.1) + (1.2 if 0.5 <= x <= 1.0 else 0), [-mp.inf, -1, 0.5, 1, mp.inf]),
             (d.Normal(0.2, 0.3), lambda x: mp.npdf(x, 0.2, 0.3), [-mp.inf, 0, 0.2, mp.inf])]
    for dist, density, points in cases:
        for p in range(1, 5):
            with mp.workdps(30):
                exact = mp.quad(lambda x: abs(x) ** p * density(x), points)
            assert absolute_moment_bound(dist, p) >= float(exact) * (1 - 1e-9), (dist.describe(), p)


SMALL_ANGLE_NOISE = """
name: small-angle-noise
horizon: {steps: 3, dt: 0.1}
states: [x, y]
controls:
  v: {guess: 1.0}
  th: {guess: 0.3}
noise:
  wth: {dist: uniform, low: -0.1, high: 0.1}
dynamics:
  x: x + dt*v*cos(th + wth)
  y: y + dt*v*sin(th + wth)
initial:
  x: {dist: constant, value: 0}
  y: {dist: constant, value: 0}
goal: {p: x**2 + y**2 - 4, risk: 0.1}
bound: moments
order: 8
cost: {stage: v**2}
"""


def _central_moments_of_y() -> dict[int, float]:
    """E[(y_3 - E y_3)^j] from the compiled moments (order 8 carries degree 16)."""
    system = compile_problem(parse_problem(SMALL_ANGLE_NOISE, "small_angle_noise.yaml"))
    m = system.propagate(system.guess_controls())[system.steps]
    mean = m[system.basis_index[(0, 1)]]
    return {j: sum(math.comb(j, i) * m[system.basis_index[(0, i)]] * (-mean) ** (j - i) for i in range(j + 1))
            for j in (4, 8, 12, 16)}


def test_moments_through_a_small_noise_angle_agree_with_monte_carlo(monkeypatch):
    """y' = y + dt v sin(th + w), w uniform on +-0.1, at order 8: its central moments up to 16
    come out of the noise's E[cos(w)^i sin(w)^j]. Written through cosines (sin^2 = 1 - cos^2)
    those are sums of O(1) terms that cancel to (0.1)^16, and E[(y - E y)^16] came out
    -5.5e-26, negative and 200 times its size (2.4e-28); with sin's powers kept, within Monte
    Carlo's reach of it (4e6 samples, fixed seed). The old orientation is checked to fail."""
    import riskplan.compile.augment as augment

    w = np.random.default_rng(0).uniform(-0.1, 0.1, size=(3, 4_000_000))
    y = (0.1 * np.sin(0.3 + w)).sum(axis=0)
    sampled = {j: float(np.mean((y - y.mean()) ** j)) for j in (4, 8, 12, 16)}
    compiled = _central_moments_of_y()
    for j, value in compiled.items():
        assert value == pytest.approx(sampled[j], rel=0.02 if j <= 12 else 0.25), (j, value, sampled[j])
    monkeypatch.setattr(augment, "_sine_is_larger", lambda dist, freq: True)
    old = _central_moments_of_y()
    assert old[16] < 0 or abs(old[16] / sampled[16] - 1) > 1, old[16]


def test_the_reduced_atom_is_the_larger_one():
    """Noise about 0 keeps sin's powers, noise about pi/2 keeps cos's (sin near 1 there)."""
    from riskplan.compile.augment import _sine_is_larger

    assert not _sine_is_larger(d.Uniform(-0.1, 0.1), 1.0)
    assert not _sine_is_larger(d.Normal(0.0, 0.3), 2.0)
    assert _sine_is_larger(d.Normal(HALF_PI, 0.02), 1.0)
    assert _sine_is_larger(d.Uniform(1.4, 1.8), 1.0)
