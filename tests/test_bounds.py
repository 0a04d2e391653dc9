"""VP and Cantelli bounds: known numbers, and equivalence with the inequalities as written."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from riskplan import bounds


def test_vp_known_numbers():
    # E[q] = 1, Var = 1/4: rho = 0.25/1.25 = 0.2 <= 3/8, first branch: 4/9 * 0.2
    assert bounds.risk_bound(1.0, 1.25, "vp") == pytest.approx(4 / 9 * 0.2)
    # E[q] = 1, Var = 1: rho = 0.5 > 3/8, second branch: 4/3 * 0.5 - 1/3 = 1/3
    assert bounds.risk_bound(1.0, 2.0, "vp") == pytest.approx(1 / 3)
    # branches meet at rho = 3/8 with value 1/6
    assert bounds.risk_of_rho(3 / 8, "vp") == pytest.approx(1 / 6)
    # nothing is certified when E[q] <= 0, even with no spread (q = -1 surely)
    assert bounds.risk_bound(-1.0, 1.0, "vp") == 1.0
    assert bounds.risk_bound(0.0, 0.0, "vp") == 1.0


def test_cantelli_known_numbers():
    # Var/(Var + E^2) = 0.25/1.25
    assert bounds.risk_bound(1.0, 1.25, "cantelli") == pytest.approx(0.2)
    assert bounds.risk_bound(2.0, 4.0, "cantelli") == 0.0  # deterministic and positive


def test_kappa_for_the_papers_risk():
    # VP at 0.1: rho <= 9*0.1/4 = 0.225, so E[q] >= sqrt(0.775) sqrt(E[q^2])
    assert bounds.kappa(0.1, "vp") == pytest.approx(math.sqrt(0.775))
    assert bounds.kappa(0.1, "cantelli") == pytest.approx(math.sqrt(0.9))
    # above 1/6 the second VP branch is the binding one
    assert bounds.rho_max(0.3, "vp") == pytest.approx((3 * 0.3 + 1) / 4)


def test_vp_is_less_conservative_than_cantelli():
    for rho in (0.01, 0.1, 0.3, 0.6, 0.9):
        assert bounds.risk_of_rho(rho, "vp") <= bounds.risk_of_rho(rho, "cantelli")


@settings(max_examples=300, deadline=None)
@given(mean=st.floats(-2, 2), var=st.floats(0, 4), risk=st.floats(0.01, 0.9),
       bound=st.sampled_from(["vp", "cantelli"]))
def test_kappa_form_equals_the_inequalities(mean, var, risk, bound):
    """E[q] >= kappa sqrt(E[q^2]) holds exactly when the issue's inequalities do (VP:
    (4/9) Var <= risk E[q^2] and (4/3) Var <= (risk + 1/3) E[q^2], E[q] >= 0; Cantelli:
    Var <= risk/(1-risk) E[q]^2, E[q] >= 0), away from the boundary."""
    second = var + mean**2
    slack = mean - bounds.kappa(risk, bound) * math.sqrt(second)
    if abs(slack) < 1e-6 * math.sqrt(second) or second < 1e-12:
        return
    assert (slack >= 0) == bounds.paper_inequalities(mean, second, risk, bound)
    assert (slack >= 0) == (bounds.risk_bound(mean, second, bound) <= risk + 1e-12)


def test_paper_first_branch_only_is_needlessly_strict_above_one_sixth():
    """At risk 0.34, moments with rho = 0.5 are certified by the whole VP inequality (its
    bound is 1/3), while the paper's form, which also needs E[q]^2 >= (5/8) E[q^2], rejects
    them: riskplan's rows accept what the paper's refuse, and only there."""
    mean, second = 1.0, 2.0  # rho = 1 - 1/2 = 0.5
    assert bounds.risk_bound(mean, second, "vp") == pytest.approx(1 / 3)
    assert mean - bounds.kappa(0.34, "vp") * math.sqrt(second) >= 0  # the NLP row holds
    assert not mean**2 >= 5 / 8 * second  # the paper's second condition fails
    assert bounds.risk_bound(mean, second, "vp") > 1 / 6  # so the first branch alone would not do
