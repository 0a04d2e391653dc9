"""Measured risks against their bounds: the verify report."""

from __future__ import annotations

import statistics
from typing import Any

import numpy as np

from riskplan import __version__
from riskplan.spec.problem import Problem
from riskplan.status import Status
from riskplan.verify import native
from riskplan.verify.binomial import CONFIDENCE, clopper_pearson, resolution, samples_needed
from riskplan.verify.montecarlo import Counts


def _ratio(bound: float | None, measured: float) -> float | None:
    if bound is None or measured == 0:
        return None
    return bound / measured


def _failure(what: str, measured: float, upper: float, risk: float, n: int, strict: bool) -> str:
    """An exceedance, or under --strict a risk the samples cannot confirm (measured within
    the risk, its upper confidence limit above it)."""
    if strict and measured <= risk:
        need = samples_needed(risk, measured)
        return (f"{what}: too few samples to confirm the risk {risk:g} (measured {measured:.3g}, upper "
                f"{upper:.3g} with {n:,} samples; needs about {need:,})")
    return f"{what}: measured {measured:.5f}{f' (upper {upper:.5f})' if strict else ''} > bound {risk:g}"


#: hits that make a measured frequency (and so the tightness) resolved to about 10%
RESOLVED_HITS = 100


def _tightness(step: int, bound: float | None, hits: int, n: int) -> dict[str, Any] | None:
    """bound / measured at the binding step, with its interval from the measured one's;
    unresolved (with about the samples it needs) below RESOLVED_HITS hits."""
    if bound is None:
        return None
    lo, hi = clopper_pearson(hits, n)
    resolved = hits >= RESOLVED_HITS
    needed = int(np.ceil(RESOLVED_HITS * n / hits)) if hits else int(np.ceil(RESOLVED_HITS / max(hi, 1e-300)))
    return {
        "step": step, "bound": bound, "hits": hits, "measured": hits / n,
        "ratio": bound / (hits / n) if hits else None,
        "interval": [bound / hi if hi > 0 else None, bound / lo if lo > 0 else None],
        "resolved": resolved, "samples_needed": None if resolved else needed,
    }


def tightness_summary(obstacles: dict[str, Any], goal: dict[str, Any] | None) -> dict[str, Any]:
    entries = {name: o.get("tightness") for name, o in obstacles.items()}
    if goal is not None:
        entries["goal"] = goal.get("tightness")
    resolved = {k: t["ratio"] for k, t in entries.items() if t and t["resolved"]}
    unresolved = {k: {"samples_needed": t["samples_needed"], "hits": t["hits"]}
                  for k, t in entries.items() if t and not t["resolved"]}
    worst = max(resolved, key=lambda k: resolved[k]) if resolved else None
    return {"worst": None if worst is None else {"constraint": worst, "ratio": resolved[worst]},
            # statistics' median, not numpy's: numpy's imports numpy.ma (55 ms)
            "median": float(statistics.median(resolved.values())) if resolved else None,
            "unresolved": unresolved}


def _resolution_notes(problem: Problem, obstacles: dict[str, Any], goal: dict[str, Any] | None,
                      n: int) -> list[str]:
    """Risks below what N samples resolve: 0 hits there confirm nothing by themselves."""
    smallest = resolution(n)
    notes = []
    risks = [(name, o["risk"]) for name, o in obstacles.items()]
    if goal is not None:
        risks.append(("goal", goal["risk"]))
    for name, risk in risks:
        if risk < smallest:
            notes.append(f"{name}: the risk {risk:g} is below the resolution of {n:,} samples ({smallest:.2g}); "
                         f"confirming it needs about {samples_needed(risk):,} samples")
    return notes


def _engine_notes(problem: Problem, counts: Counts) -> list[str]:
    """Why the Monte Carlo ran in numpy, where the compiled kernel was wanted."""
    why = native.unavailable(problem) if counts.engine == "numpy" else None
    if why is None or why in (native.OFF, native.NOT_BUILT):
        return []
    return [f"the Monte Carlo ran in numpy ({why}); with a C compiler it runs about 1.5-2x faster"]


def _obstacle(problem: Problem, o: Any, counts: Counts, bounds: list[float] | None, strict: bool,
              failures: list[str]) -> dict[str, Any]:
    """One obstacle's rows (every step; step 0 is reported, not constrained) and its worst step."""
    n = counts.samples
    rows: list[dict[str, Any]] = []
    for k in range(0, problem.steps + 1):
        hits = int(counts.obstacle_hits[o.name][k])
        measured = hits / n
        lo, hi = clopper_pearson(hits, n)
        mb = None if (bounds is None or k == 0) else float(bounds[k - 1])
        rows.append({
            "k": k, "t": k * problem.dt, "hits": hits, "measured": measured, "ci": [lo, hi],
            "bound": o.risk if k >= 1 else None, "moment_bound": mb, "ratio": _ratio(mb, measured),
            "constrained": k >= 1,
        })
        if k >= 1 and (hi if strict else measured) > o.risk:
            failures.append(_failure(f"{o.name} at step {k}", measured, hi, o.risk, n, strict))
    constrained = [r for r in rows if r["constrained"]]
    worst = max(constrained, key=lambda r: r["measured"])
    bounded = [r for r in constrained if r["moment_bound"] is not None]
    binding = max(bounded, key=lambda r: (r["moment_bound"], -r["k"])) if bounded else None
    return {"risk": o.risk, "bound_kind": o.bound, "steps": rows,
            "tightness": None if binding is None else _tightness(binding["k"], binding["moment_bound"],
                                                                 binding["hits"], n),
            "max_measured": worst["measured"], "max_step": worst["k"],
            "samples_needed": samples_needed(o.risk, worst["measured"]),
            "max_moment_bound": max((r["moment_bound"] or 0.0) for r in constrained)
            if bounds is not None else None}


def _goal(problem: Problem, counts: Counts, moment_bound: float | None, strict: bool,
          failures: list[str]) -> dict[str, Any] | None:
    """Reach and miss frequencies of the goal at the last step, with their intervals."""
    if problem.goal is None or counts.goal_reached is None:
        return None
    n = counts.samples
    risk = problem.goal.risk
    reached = counts.goal_reached
    miss = (n - reached) / n
    lo, hi = clopper_pearson(reached, n)
    mlo, mhi = clopper_pearson(n - reached, n)
    if (mhi if strict else miss) > risk:
        if strict and miss <= risk:
            failures.append(_failure("goal miss", miss, mhi, risk, n, strict))
        else:
            failures.append(f"goal: reached {reached / n:.5f}{f' (lower {lo:.5f})' if strict else ''} "
                            f"< required {1 - risk:g}")
    return {
        "risk": risk, "bound_kind": problem.goal.bound,
        "reach": reached / n, "reach_ci": [lo, hi], "required_reach": 1 - risk,
        "miss": miss, "miss_ci": [mlo, mhi], "moment_bound": moment_bound,
        "ratio": _ratio(moment_bound, miss), "samples_needed": samples_needed(risk, miss),
        "tightness": _tightness(problem.steps, moment_bound, n - reached, n),
    }


def _recheck_certificates(problem: Problem, exported: dict[str, Any] | None, failures: list[str]) -> dict[str, Any]:
    """Every exported moments-bound certificate recomputed from its polynomial and moments:
    g >= 0, g >= 1 on q <= 0, and E[g(q)] plus the moments' error within the bound and the risk."""
    from riskplan.bounds.moments import recheck

    out: dict[str, Any] = {}
    risks = {c.name: c.risk for c in problem.constraints}
    for name, entry in (exported or {}).items():
        bad = {}
        for step, cert in entry.get("steps", {}).items():
            why = recheck(cert)
            if why is None and name in risks and float(cert["bound"]) > risks[name]:
                why = f"the bound {float(cert['bound']):.6g} exceeds the risk {risks[name]:g}"
            if why is not None:
                bad[step] = why
        out[name] = {"checked": len(entry.get("steps", {})), "valid": not bad, **({"failures": bad} if bad else {})}
        failures += [f"certificate of {name} at step {k}: {why}" for k, why in bad.items()]
    return out


def judge(problem: Problem, counts: Counts, solution: dict[str, Any], seed: int,
          strict: bool = False) -> dict[str, Any]:
    """The report: per obstacle and step the measured frequency, its 99.9% Clopper-Pearson
    interval, the bound of the problem file, the solution's moment bound and their ratio;
    the goal likewise; whether everything is within its bound."""
    n = counts.samples
    method = solution.get("method", "moments")
    # a baseline's risk_bounds are its own estimates, not bounds: nothing to hold them to
    moment = (solution.get("risk_bounds") or {}) if method == "moments" else {}
    moment_obstacles = moment.get("obstacles") or {}
    failures: list[str] = []
    obstacles = {o.name: _obstacle(problem, o, counts, moment_obstacles.get(o.name), strict, failures)
                 for o in problem.obstacles}
    goal = _goal(problem, counts, moment.get("goal"), strict, failures)
    notes = _resolution_notes(problem, obstacles, goal, n) + _engine_notes(problem, counts)
    tlo, thi = clopper_pearson(counts.trajectory_hits, n)
    trajectory: dict[str, Any] = {"hits": counts.trajectory_hits, "measured": counts.trajectory_hits / n,
                                  "ci": [tlo, thi]}
    if problem.mission_risk is not None:
        trajectory.update(risk=problem.mission_risk, moment_bound=moment.get("mission"))
        if (thi if strict else counts.trajectory_hits / n) > problem.mission_risk:
            failures.append(_failure("mission (any obstacle, any step)", counts.trajectory_hits / n, thi,
                                     problem.mission_risk, n, strict))
    certificates = _recheck_certificates(problem, solution.get("certificates"), failures)
    status = solution.get("status", Status.SOLVED.value)
    if status != Status.SOLVED:
        failures.insert(0, f"plan not solved (status {status})")
    return {
        "riskplan_version": __version__,
        "problem": problem.name,
        "problem_sha256": problem.sha256,
        "solution_status": status,
        "method": method,
        "samples": n,
        "seed": seed,
        "confidence": CONFIDENCE,
        "strict": strict,
        "obstacles": obstacles,
        "goal": goal,
        "tightness": tightness_summary(obstacles, goal),
        **({"certificates": certificates} if certificates else {}),
        "trajectory_risk": trajectory,
        "state_mean": np.asarray(counts.state_mean).tolist(),
        "state_std": np.asarray(counts.state_std).tolist(),
        "resolution": resolution(n),
        "passed": not failures,
        "failures": failures,
        "notes": notes,
        "engine": counts.engine,
        "timings_s": {"simulate": counts.seconds},
    }
