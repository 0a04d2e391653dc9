"""``riskplan compare``: one problem planned with every method, each plan verified by the same
Monte Carlo (same samples, same seed), side by side.

Per method: its status, whether it certifies, the cost it reports and the plan's exact
expected cost (from the exact moments, the same yardstick for every method), its solve
time, the worst per-step obstacle risk and the goal miss it claims (a bound for
``moments``, an estimate for the baselines) against what Monte Carlo measures, and whether
every risk of the file holds. A method that fails still has its row.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from riskplan.spec.problem import Problem
from riskplan.status import Status


def expected_cost(system: Any, controls: np.ndarray) -> float:
    """The plan's expected cost from exactly propagated moments."""
    from riskplan.nlp.steps import step_functions
    from riskplan.nlp.transcription import expected_cost as cost_of

    moments = system.propagate(controls)
    return float(cost_of(system, step_functions(system), lambda k: moments[k], np.asarray(controls).T))


def _claimed(risk_bounds: dict[str, Any]) -> tuple[float | None, float | None]:
    per_step = [max(v) for v in (risk_bounds.get("obstacles") or {}).values() if v]
    return (max(per_step) if per_step else None), risk_bounds.get("goal")


def _row(method: str, solution: Any, report: Any, system: Any, seconds: float) -> dict[str, Any]:
    doc = solution.document
    claimed_obstacle, claimed_goal = _claimed(doc.get("risk_bounds") or {})
    worst = max(report.obstacles.items(), key=lambda kv: kv[1]["max_measured"], default=None)
    row: dict[str, Any] = {
        "method": method, "status": str(doc["status"]), "certified": bool(doc.get("certified")),
        "objective": doc.get("objective"),
        "expected_cost": expected_cost(system, solution.controls) if np.all(np.isfinite(solution.controls)) else None,
        "seconds": seconds,
        "claimed_obstacle_risk": claimed_obstacle,
        "measured_obstacle_risk": None if worst is None else worst[1]["max_measured"],
        "worst_obstacle": None if worst is None else f"{worst[0]} (k={worst[1]['max_step']})",
        "claimed_goal_miss": claimed_goal,
        "measured_goal_miss": None if report.goal is None else report.goal["miss"],
        "goal_reach": None if report.goal is None else report.goal["reach"],
        "trajectory_risk": report.trajectory_risk["measured"],
        "risks_hold": report.passed if doc["status"] == Status.SOLVED else False,
        "failures": [f for f in report.failures if not f.startswith("plan not solved")],
    }
    if "scenarios" in doc:
        row["scenarios"] = doc["scenarios"]
    if method == "moments":
        row["bounds"] = sorted({str(c.bound) for c in solution.run.problem.constraints}) if solution.run else []
    return row


def run(problem: Problem, methods: tuple[str, ...], samples: int, seed: int, scenarios: int | None = None,
        jobs: int | None = None, say: Callable[[str], None] | None = None,
        bound: str | None = None) -> dict[str, Any]:
    """Solve with each method, verify each plan with the same samples; the comparison document.
    ``bound`` bounds the moment planner's constraints instead of the file's bounds."""
    from riskplan import api
    from riskplan.compile.cache import compiled

    say = say or (lambda _msg: None)
    system, _ = compiled(problem.with_bound("cantelli"))
    rows = []
    for method in methods:
        say(f"{method}: solving")
        started = time.perf_counter()
        solution = api.solve(problem, method=method, jobs=jobs,
                             scenarios=scenarios if method == "scenario" else None,
                             bound=bound if method == "moments" else None)
        seconds = time.perf_counter() - started
        say(f"{method}: verifying with {samples:,} samples")
        report = api.verify(problem, solution, samples=samples, seed=seed)
        rows.append(_row(method, solution, report, system, seconds))
    return {"problem": problem.name, "file": problem.file, "samples": samples, "seed": seed,
            "risks": {"obstacles": {o.name: o.risk for o in problem.obstacles},
                      "goal": problem.goal.risk if problem.goal is not None else None,
                      "mission": problem.mission_risk},
            "rows": rows}


def _num(value: float | None, fmt: str = ".4g") -> str:
    return "-" if value is None else format(value, fmt)


def table(doc: dict[str, Any]) -> Any:
    from rich.table import Table

    risks = doc["risks"]
    obstacle_risks = sorted(set(risks["obstacles"].values()))
    allowed = "/".join(f"{r:g}" for r in obstacle_risks) or "-"
    t = Table(title=f"riskplan compare: {doc['problem']} (Monte Carlo: {doc['samples']:,} samples, seed "
              f"{doc['seed']}; obstacle risk <= {allowed} per step, goal miss <= {_num(risks['goal'], 'g')})",
              title_justify="left")
    for col in ("method", "status", "certified", "cost (exact E)", "solve s", "obstacle risk claimed",
                "measured (worst step)", "goal miss claimed", "measured", "risks hold"):
        t.add_column(col, justify="left" if col in ("method", "status") else "right")
    for r in doc["rows"]:
        hold = "[green]yes[/]" if r["risks_hold"] else "[red]no[/]"
        bounds = f" (bound {', '.join(r['bounds'])})" if r.get("bounds") else ""
        detail = f" (N={r['scenarios']})" if "scenarios" in r else bounds
        t.add_row(r["method"] + detail, r["status"],
                  "yes" if r["certified"] else "no", _num(r["expected_cost"], ".5g"), f"{r['seconds']:.1f}",
                  _num(r["claimed_obstacle_risk"], ".3g"),
                  f"{_num(r['measured_obstacle_risk'], '.3g')} {r['worst_obstacle'] or ''}".strip(),
                  _num(r["claimed_goal_miss"], ".3g"), _num(r["measured_goal_miss"], ".3g"), hold)
    return t
