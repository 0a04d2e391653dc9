"""Full orders that carry many moments (riskplan.solve.loworder.lower_first): the problem is
solved at order 4 first and the full orders from its plan; the usual starts run at the full
orders only where that plan is not certified there. The threshold is lowered here so that a
small problem takes the route (aerial.yaml at --order 8, which takes it by default, runs for
40 s)."""

from __future__ import annotations

import importlib

import pytest
from conftest import ASSETS, assert_confirmed

from riskplan import api
from riskplan.spec import load_problem
from riskplan.status import Status

FILE = ASSETS / "moments" / "moving_bimodal.yaml"


@pytest.fixture
def lower_first_everywhere(monkeypatch):
    loworder = importlib.import_module("riskplan.solve.loworder")
    monkeypatch.setattr(loworder, "FIRST_LOWER_ABOVE", 0)


def _counting(monkeypatch, fail_the_lower_plan: bool = False, fail_with_full: bool = False) -> list[str]:
    """riskplan.solve.solve wrapped: the labels of the guesses it was given ("" for the
    usual starts, "+full" appended where some constraint had the full certificate from the
    start); with ``fail_the_lower_plan``, the order-4 plan's solve at the full orders reports
    no certified plan, with ``fail_with_full`` only where it had full certificates."""
    planner = importlib.import_module("riskplan.solve")
    solve = planner.solve
    calls: list[str] = []

    def counted(system, *args, **kwargs):
        full = max(c.order for c in system.constraints) > 4
        label = kwargs.get("label", "") if kwargs.get("guess") is not None else ""
        if full:
            calls.append(label + ("+full" if kwargs.get("full") else ""))
        result = solve(system, *args, **kwargs)
        if full and label == "order-4 plan" and (fail_the_lower_plan or (fail_with_full and kwargs.get("full"))):
            result.status = Status.INFEASIBLE
        return result

    monkeypatch.setattr(planner, "solve", counted)
    return calls


def test_the_full_orders_start_from_the_order_4_plan_alone_where_it_is_certified(monkeypatch,
                                                                                lower_first_everywhere):
    problem = load_problem(FILE)
    calls = _counting(monkeypatch)
    solution = api.solve(problem, cache=False)
    low = solution.document["low_order"]
    assert solution.solved, solution.message
    assert [c.removesuffix("+full") for c in calls] == ["order-4 plan"]   # no usual start at the full orders
    assert low["first"] and low["used"] and low["order"] == 4
    assert [s["label"] for s in solution.starts] == ["order-4 plan"]
    assert solution.objective <= low["objective"] * (1 + 1e-9)
    assert {v["order"] for v in solution.document["bound_check"].values()} == {8}
    assert_confirmed(problem, solution.controls)
    monkeypatch.undo()
    usual = api.solve(problem)   # the usual starts first: the same plan within 1%
    assert usual.solved and not (usual.document.get("low_order") or {}).get("first", False)
    assert solution.objective == pytest.approx(usual.objective, rel=0.01)


def test_where_the_order_4_plan_is_not_certified_at_the_full_orders_the_usual_starts_decide(monkeypatch,
                                                                                           lower_first_everywhere):
    problem = load_problem(FILE)
    calls = _counting(monkeypatch, fail_the_lower_plan=True)
    solution = api.solve(problem, cache=False)
    low = solution.document["low_order"]
    assert solution.solved, solution.message
    assert [c.removesuffix("+full") for c in calls][-2:] == ["order-4 plan", ""]
    assert calls.count("order-4 plan") <= 1 and len(calls) <= 3   # the lower plan's solve is not run again after
    assert low["first"]
    labels = [s["label"] for s in solution.starts]
    assert labels[-1] == "order-4 plan" and len(labels) > 1
    # the plan kept is a usual start's, or the order-4 plan itself where the full orders
    # certify it as it is and it costs less (never the continuation reported as failed)
    assert solution.document["start"] < len(labels) - 1 or low["as_is"]
    assert solution.objective <= low["objective"] * (1 + 1e-9)
    assert_confirmed(problem, solution.controls)


def test_small_full_orders_keep_the_usual_starts_first(monkeypatch):
    """Below the threshold (this file's order 8: 45 moments) the usual starts go first."""
    problem = load_problem(ASSETS / "moments" / "point_bimodal.yaml")
    calls = _counting(monkeypatch)
    solution = api.solve(problem)
    assert solution.solved
    assert calls and calls[0] == ""
    assert not (solution.document.get("low_order") or {}).get("first", False)


def test_from_the_order_4_plan_the_full_certificate_goes_in_from_the_start(monkeypatch, lower_first_everywhere):
    """point_bimodal's goal is binding at order 4, and at order 8 its best bound falls short of
    the one-square one (riskplan.solve.refine): from the order-4 plan the full orders bound it
    with the full certificate from the start, one solve where the usual route solves with the
    one-square certificate and then again with the full one, to the same plan."""
    problem = load_problem(ASSETS / "moments" / "point_bimodal.yaml")
    calls = _counting(monkeypatch)
    solution = api.solve(problem, cache=False)
    low = solution.document["low_order"]
    assert solution.solved, solution.message
    assert calls == ["order-4 plan+full"] and low["full"] == ["goal"] and low["used"]
    assert solution.document.get("full_certificate") is None        # nothing left to solve again
    assert solution.document["bound_check"]["goal"]["upper"] <= 0.1
    assert_confirmed(problem, solution.controls)
    monkeypatch.undo()
    usual = api.solve(problem)
    assert usual.document["full_certificate"]["used"]
    assert solution.objective == pytest.approx(usual.objective, rel=1e-4)


def test_where_the_full_certificate_from_the_start_certifies_nothing_the_one_square_one_goes_once_more(
        monkeypatch, lower_first_everywhere):
    problem = load_problem(ASSETS / "moments" / "point_bimodal.yaml")
    calls = _counting(monkeypatch, fail_with_full=True)
    solution = api.solve(problem, cache=False)
    assert solution.solved, solution.message
    assert calls == ["order-4 plan+full", "order-4 plan"]
    assert solution.document["low_order"]["full"] == [] and solution.document["low_order"]["used"]
    assert solution.document["full_certificate"]["used"]   # the one-square plan, then the full certificate
