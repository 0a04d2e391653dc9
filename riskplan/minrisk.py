"""``solve --min-risk``: the smallest risks the two-moment bounds certify for a problem, with
what Monte Carlo measures for the plans that reach them (so the cost of the bound shows)."""

from __future__ import annotations

import time
from typing import Any

from riskplan.pipeline import SolveRun
from riskplan.status import Status


def refuse_higher_orders(system: Any) -> None:
    """--min-risk searches the two-moment bounds: an InputError for a compiled ``system``
    whose constraints use more moments (the default moments bound where its order is above 2)."""
    from riskplan.errors import InputError

    higher = [c.name for c in system.constraints if c.order > 2]
    if higher:
        raise InputError(f"--min-risk searches the two-moment bounds, and {', '.join(higher)} use the moments "
                         "bound with more moments",
                         hint="add --bound cantelli (or vp) to find the smallest risks those certify")


def add_min_risk(run: SolveRun, verbose: bool = False, samples: int = 100_000, seed: int = 0) -> dict[str, Any]:
    """Smallest certifiable risks for ``run``'s problem, with what Monte Carlo measures for
    the plans that reach them (so the cost of the bound shows). Adds ``min_risk`` to the
    document; the controls become the min-risk plan when the problem itself was not solved."""
    from riskplan.solve import min_risk
    from riskplan.verify.montecarlo import simulate

    refuse_higher_orders(run.system)
    started = time.perf_counter()
    solved = run.document["status"] == Status.SOLVED
    found = min_risk(run.system, run.result.transcription, verbose,
                     start=run.result.controls if solved else None)
    problem = run.problem
    goal_bound = problem.goal.bound if problem.goal is not None else problem.bound
    obstacle_bound = problem.obstacles[0].bound if problem.obstacles else problem.bound
    info: dict[str, Any] = {
        "goal": found.levels(goal_bound)["goal"],
        "obstacles": found.levels(obstacle_bound)["obstacles"],
        "bound": {"goal": goal_bound, "obstacles": obstacle_bound},
        "vp": found.levels("vp"),
        "cantelli": found.levels("cantelli"),
        "goal_risk_held": found.goal_risk_used,
        "measured_samples": samples,
        "converged": found.converged,
    }
    if found.goal_controls is not None:
        counts, _ = simulate(problem, found.goal_controls, samples, seed)
        info["goal_measured"] = 1.0 - (counts.goal_reached or 0) / samples
    if found.obstacle_controls is not None:
        counts, _ = simulate(problem, found.obstacle_controls, samples, seed)
        info["obstacles_measured"] = max(float(h[1:].max()) for h in counts.obstacle_hits.values()) / samples
    info["seconds"] = time.perf_counter() - started
    run.document["min_risk"] = info
    if not solved:
        plan = found.obstacle_controls if found.obstacle_controls is not None else found.goal_controls
        if plan is not None:
            run.document["controls"] = {c.name: [float(v) for v in plan[:, i]]
                                        for i, c in enumerate(problem.controls)}
            run.document["message"] = (run.document.get("message", "") +
                                       "; controls are the plan that reaches the smallest risks")
    return info


def describe_min_risk(info: dict[str, Any]) -> list[str]:
    if not info.get("converged", True):
        return ["the search for the smallest certifiable risks did not converge: no plan it tried was certified "
                "below risk 1 (try --starts, or give the controls a guess)"]
    lines = []
    n = info["measured_samples"]
    if info.get("goal") is not None:
        lines.append(
            f"smallest goal risk certified: {info['vp']['goal']:.4f} (VP), {info['cantelli']['goal']:.4f} "
            f"(Cantelli); Monte Carlo miss of that plan ({n:,} samples): {info.get('goal_measured', float('nan')):.4f}")
    if info.get("obstacles") is not None:
        held = info.get("goal_risk_held")
        cond = f", the goal held at risk {held:.4g}" if held is not None else ""
        lines.append(
            f"smallest common obstacle risk certified{cond}: {info['vp']['obstacles']:.4f} (VP), "
            f"{info['cantelli']['obstacles']:.4f} (Cantelli); Monte Carlo worst step of that plan: "
            f"{info.get('obstacles_measured', float('nan')):.4f}")
    return lines
