"""A moments-bound constraint solved at the order its certification can use
(riskplan.solve.usable): the orders found from a certification, the system with them, the
warning, and a plan of a vehicle with a heading at risk 0.001 that is certified only so and
that Monte Carlo confirms, in UTM coordinates and at the origin alike."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from conftest import ASSETS, assert_confirmed

from riskplan import api
from riskplan.bounds.moments import Certificate
from riskplan.compile import compile_problem
from riskplan.solve.usable import lowered, lowered_warnings, usable_orders
from riskplan.spec import load_problem

HEADING = ASSETS / "moments" / "heading_tiny_risk.yaml"


def _certificate(used: int) -> Certificate:
    return Certificate(np.ones(used + 1), np.ones(used + 1), "one-square")


def _constraint(order: int, used: list[int | None], upper: list[float], risk: float = 0.1) -> SimpleNamespace:
    return SimpleNamespace(order=order, risk=risk, upper=np.array(upper),
                           certificates=[None if u is None else _certificate(u) for u in used])


def test_only_constraints_short_of_their_risk_where_fewer_moments_were_used_are_lowered():
    cert = SimpleNamespace(constraints=[
        _constraint(8, [8, 6, 4], [0.05, 0.2, 0.3]),     # short at two steps: the lowest order there
        _constraint(6, [2, 6], [0.05, 0.2]),             # fewer moments only where within its risk
        _constraint(4, [None, 4], [1.0, 0.2]),           # no certificate at all: nothing to lower to
        _constraint(2, [None, None], [0.5, 0.5]),        # two moments already
    ])
    assert usable_orders(cert) == {0: 4}


def test_the_lowered_system_cuts_the_rows_and_keeps_the_rest():
    problem = load_problem(ASSETS / "moments" / "corridor_far.yaml")
    system = compile_problem(problem)
    high = [i for i, c in enumerate(system.constraints) if c.order > 2]
    assert high, "the file has a moments bound above two moments"
    i = high[0]
    order = system.constraints[i].order
    two = lowered(system, {i: 2})
    assert two.constraints[i].order == 2 and two.constraints[i].powers is None
    assert np.array_equal(two.constraints[i].mean, system.constraints[i].mean)
    assert [c.order for j, c in enumerate(two.constraints) if j != i] == \
           [c.order for j, c in enumerate(system.constraints) if j != i]
    if order > 4:
        four = lowered(system, {i: 4})
        assert four.constraints[i].powers.shape[1] == 5
        assert np.array_equal(four.constraints[i].powers, system.constraints[i].powers[:, :5])
    assert lowered_warnings(system, system) == []
    (warning,) = lowered_warnings(system, two)
    assert warning.startswith(f"{system.constraints[i].name}: certified with 2 moments of q, not the {order} asked")


def _at_the_origin() -> str:
    text = HEADING.read_text()
    for far, near in (("512000.00", "0.00"), ("512000.04", "0.04"), ("4100000.00", "0.00"), ("4100000.04", "0.04"),
                      ("512001.5", "1.5"), ("512003", "3"), ("4100000.02", "0.02")):
        text = text.replace(far, near)
    assert "5120" not in text and "41000" not in text
    return text


@pytest.mark.slow
def test_a_heading_at_risk_0001_is_certified_with_the_goal_at_two_moments_and_confirmed():
    """Order auto takes two moments (no plan), then four: there the goal's E[q^4] has an
    error estimate that its Hankel matrix cannot absorb, so the NLP's order-4 goal row ends at
    plans whose certified bound (two moments) misses 0.1 (exit 3 without solving again with
    the goal at two moments). The same plan in UTM coordinates and at the origin (to 1%: the
    margin below each risk is twice the error estimate where it fell short, which is not the
    same in both; measured 13.2032 and 13.1589), and Monte Carlo confirms both."""
    objectives = []
    for problem in (load_problem(HEADING), api.parse_problem(_at_the_origin(), "heading_origin.yaml")):
        solution = api.solve(problem)
        assert solution.solved, solution.message
        checks = solution.document["bound_check"]
        assert checks["post"]["order"] == 4 and "order" not in checks["goal"]
        assert checks["post"]["upper"] <= 0.001 and checks["goal"]["upper"] <= 0.1
        assert any(w.startswith("goal: certified with 2 moments of q, not the 4 asked")
                   for w in solution.document["warnings"])
        assert_confirmed(problem, solution.controls, samples=100_000)
        objectives.append(solution.objective)
    assert objectives[0] == pytest.approx(objectives[1], rel=1e-2)
