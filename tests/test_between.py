"""The mean path between steps: a plan that steps over an obstacle is named in a warning."""

from __future__ import annotations

import numpy as np

import riskplan
from riskplan.compile import compile_problem
from riskplan.solve.between import crossings
from riskplan.spec import load_problem, problem_from_text
from tests.conftest import ASSETS

HOP = ASSETS / "between" / "hop.yaml"


def test_a_segment_into_an_obstacle_between_outside_steps_is_a_crossing():
    problem = load_problem(HOP)
    system = compile_problem(problem)
    over = np.array([[1.0, 0.0], [1.0, 0.0]])          # steps at x = 0, 1, 2: over the post at 0.5
    assert crossings(problem, system, over) == [("post", 0)]
    around = np.array([[1.0, 0.6], [1.0, -0.6]])        # by (1, 0.6): clear of it all the way
    assert crossings(problem, system, around) == []
    inside = np.array([[0.5, 0.0], [1.5, 0.0]])         # step 1 in the post: the step's own constraint
    assert crossings(problem, system, inside) == []


def test_a_moving_obstacle_is_met_where_it_is_between_the_steps():
    # the post crosses the line y = 0 at x = 0.5 at t = 0.5, half-way between steps 0 and 1
    text = HOP.read_text().replace("(x - 0.5)**2 + y**2 - 0.2**2", "(x - 0.5)**2 + (y - 1 + 2*t)**2 - 0.2**2")
    problem = problem_from_text(text)
    system = compile_problem(problem)
    assert crossings(problem, system, np.array([[1.0, 0.0], [1.0, 0.0]])) == [("post", 0)]   # there at t = 0.5
    assert crossings(problem, system, np.array([[0.5, 0.0], [1.5, 0.0]])) == []   # at x = 0.25 then: 0.25 off


def test_the_solution_warns_of_the_crossing_and_a_finer_horizon_does_not():
    coarse = riskplan.solve(load_problem(HOP))
    assert coarse.solved
    assert any("crosses obstacle 'post' between steps 0 and 1" in w for w in coarse.warnings)
    fine = riskplan.solve(problem_from_text(HOP.read_text().replace("steps: 2, dt: 1.0", "steps: 20, dt: 0.1")))
    assert fine.solved and not any("crosses" in w for w in fine.warnings)
