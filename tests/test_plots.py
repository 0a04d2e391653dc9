"""The plan figure's content: one main panel with the samples of every step and the whole
expected path, a risk panel with one certified-bound line and the Monte Carlo frequencies
per obstacle; smooth surfaces in 3D."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PROBLEMS

from riskplan.compile import compile_problem
from riskplan.report.plots import plan_figure
from riskplan.report.trajectory import state_statistics
from riskplan.solve import solve
from riskplan.spec import load_problem
from riskplan.verify.montecarlo import simulate


@pytest.mark.parametrize("name, three_d", [("underwater_feasible.yaml", False), ("aerial.yaml", True),
                                           ("ground_vehicle.yaml", False)])
def test_plan_figure_content(name, three_d):
    import matplotlib.pyplot as plt

    problem = load_problem(PROBLEMS / name)
    system = compile_problem(problem)
    result = solve(system)
    assert result.status == "solved"
    mean, _ = state_statistics(system, result.controls)
    counts, kept = simulate(problem, result.controls, 600, seed=2, keep=600)
    fig = plan_figure(problem, mean, kept, risk_bounds=result.risk_bounds, counts=counts)
    try:
        main = next(a for a in fig.axes if a.get_title().startswith("plan"))
        risk = next(a for a in fig.axes if a.get_title().startswith("risk per step"))
        assert (main.name == "3d") == three_d
        clouds = [c for c in main.collections if str(c.get_label()).startswith("samples k=")]
        assert [c.get_label() for c in clouds] == [f"samples k={k}" for k in range(problem.steps + 1)]
        path = [line for line in main.get_lines() if line.get_label() == "expected path"]
        assert len(path) == 1 and len(path[0].get_xdata()) == problem.steps + 1
        bound_lines = [line for line in risk.get_lines() if "certified bound" in str(line.get_label())]
        names = sorted(line.get_label().split(":")[0] for line in bound_lines)
        assert names == sorted(o.name for o in problem.obstacles)
        assert risk.get_yscale() == "log"
        monte_carlo = {str(a.get_gid()).split(":")[1] for a in risk.get_children()
                       if str(a.get_gid()).startswith(("mc:", "nohits:"))}
        assert monte_carlo == {o.name for o in problem.obstacles}
        if three_d:
            from mpl_toolkits.mplot3d.art3d import Poly3DCollection

            assert any(isinstance(c, Poly3DCollection) for c in main.collections)   # surfaces, not voxels
    finally:
        plt.close(fig)


def test_no_hits_are_drawn_at_the_upper_end_of_their_interval():
    import matplotlib.pyplot as plt

    from riskplan.verify.binomial import clopper_pearson

    problem = load_problem(PROBLEMS / "underwater_feasible.yaml")
    system = compile_problem(problem)
    result = solve(system)
    mean, _ = state_statistics(system, result.controls)
    counts, kept = simulate(problem, result.controls, 500, seed=3, keep=500)
    fig = plan_figure(problem, mean, kept, risk_bounds=result.risk_bounds, counts=counts)
    try:
        risk = next(a for a in fig.axes if a.get_title().startswith("risk per step"))
        marks = [a for a in risk.get_lines() if a.get_gid() == "nohits:disk3"]
        assert marks, "disk3 has no hits in 500 samples"
        upper = clopper_pearson(0, 500)[1]
        assert np.allclose(marks[0].get_ydata(), upper)
    finally:
        plt.close(fig)
