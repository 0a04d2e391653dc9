"""The hand-assembled Hessians of the Lagrangian (multiple shooting's; single shooting's by
the second-order adjoint) equal CasADi's own."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import ASSETS, PROBLEMS

import riskplan
from riskplan.compile.cache import compiled
from riskplan.nlp.transcription import build
from riskplan.solve.search import initial_guess


@pytest.mark.parametrize("path", [PROBLEMS / "underwater_feasible.yaml", PROBLEMS / "aerial.yaml",
                                  ASSETS / "homotopy" / "integrator_post.yaml",
                                  ASSETS / "long" / "unicycle_long.yaml"])
def test_hand_hessian_equals_automatic(path):
    problem = riskplan.load_problem(path)
    if problem.bound == "moments" and "integrator" in path.name:
        problem = problem.with_bound("cantelli")   # its default bound: 415 moments per step here
    system, _ = compiled(problem)
    program = build(system, "multiple", initial_guess(system), variables="moments")   # integrators: not in the means
    assert program.hess_lag is not None
    _equals_automatic(program)


def _equals_automatic(program):
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", program.g.numel())
    lagrangian = lam_f * program.f + ca.dot(lam_g, program.g)
    auto = ca.Function("auto", [program.x, ca.MX.sym("p", 0, 1), lam_f, lam_g],
                       [ca.triu(ca.hessian(lagrangian, program.x)[0])])
    rng = np.random.default_rng(0)
    for _ in range(2):  # away from the start, with random multipliers
        x = program.x0 * (1 + 0.05 * rng.normal(size=program.x0.size)) + 0.01 * rng.normal(size=program.x0.size)
        lam = rng.normal(size=program.g.numel())
        expected = np.asarray(auto(x, [], 0.7, lam).full())
        got = np.asarray(program.exact_hessian()(x, [], 0.7, lam).full())
        assert np.abs(got - expected).max() <= 1e-10 * max(1.0, np.abs(expected).max())


def test_no_hand_hessian_where_extras_are_variables():
    """Mission allocations and moments-bound certificates add variables the hand-written
    Jacobian and Hessian do not cover: CasADi's own are used there."""
    problem = riskplan.load_problem(PROBLEMS / "underwater_feasible.yaml").with_bound("moments", order=4)
    system, _ = compiled(problem)
    assert build(system, "multiple", initial_guess(system)).hess_lag is None


def _mission_file() -> str:
    text = (PROBLEMS / "underwater_feasible.yaml").read_text()
    return text.replace("risk: 0.1                     # per obstacle and step", "mission_risk: 0.1")


@pytest.mark.parametrize("case", ["vp", "one-square", "full", "mission", "unicycle", "aerial-moments"])
def test_single_shooting_hessian_equals_automatic(case):
    """Every kind of row and appended variable: two-moment rows, one-square certificate
    coefficients, the full certificate's polynomials and coefficient matching, the
    mission's allocation; trig states; a 3D problem with the moments bound."""
    path = {"unicycle": ASSETS / "long" / "unicycle_long.yaml", "aerial-moments": PROBLEMS / "aerial.yaml",
            "full": ASSETS / "moments" / "point_bimodal.yaml"}.get(case, PROBLEMS / "underwater_feasible.yaml")
    problem = riskplan.parse_problem(_mission_file()) if case == "mission" else riskplan.load_problem(path)
    if case in ("one-square", "mission", "aerial-moments"):
        problem = problem.with_bound("moments", order=4)
    system, _ = compiled(problem)
    full = frozenset({len(system.constraints) - 1}) if case == "full" else frozenset()
    program = build(system, "single", initial_guess(system), full=full)
    assert program.hess_lag is None and program.hessian_builder is not None  # built when first needed
    _equals_automatic(program)


def test_each_steps_shift_is_the_one_of_its_own_reference():
    """The re-centring matrices S_k are made once per set of shifts and step: a system
    re-centred on other controls (sharing the built functions) gets its own, and going back
    gives the first's again, each equal to the matrix of the binomial map made afresh."""
    from riskplan.compile.centre import recentred
    from riskplan.nlp.steps import shift_matrix

    system, _ = compiled(riskplan.load_problem(PROBLEMS / "underwater_feasible.yaml"), True)
    steps = np.arange(system.steps)[:, None]
    a, b = recentred(system, 0.5 + 0.1 * np.hstack([steps, steps])), recentred(system, np.full((system.steps, 2), 0.8))
    assert a.functions is b.functions and a.shifts is not None and b.shifts is not None
    moments = np.linspace(0.5, 2.0, system.size)
    for s in (a, b, a, b):
        for k in (0, 4, system.steps - 1):
            made = np.asarray(ca.mtimes(shift_matrix(s, k), ca.DM(moments))).ravel()
            np.testing.assert_allclose(made, s.shift(k, moments), rtol=1e-13, atol=1e-13)
    assert not np.allclose(np.asarray(shift_matrix(a, 4).nonzeros()), np.asarray(shift_matrix(b, 4).nonzeros()))
