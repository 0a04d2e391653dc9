"""Human-readable summaries (rich tables) of a solve, a verification and a check."""

from __future__ import annotations

from typing import Any

from rich.table import Table

from riskplan.numbers import digits
from riskplan.status import Status


def _fmt(value: float | None, digits: int = 4) -> str:
    if value is None:
        return "-"
    return f"{value:.{digits}f}"


def solve_table(doc: dict[str, Any], problem: Any) -> Table:
    status = doc["status"]
    colour = {Status.SOLVED: "green", Status.INFEASIBLE: "yellow"}.get(status, "red")
    table = Table(title=f"riskplan solve: {problem.name}", title_justify="left", show_header=True)
    table.add_column("item")
    table.add_column("value", justify="right")
    table.add_column("needed", justify="right")
    table.add_row("status", f"[{colour}]{status}[/]", "")
    table.add_row("solver status", doc["solver_status"], "")
    table.add_row("objective", _fmt(doc.get("objective")), "")
    rb = doc["risk_bounds"]
    method = doc.get("method", "moments")
    checks = doc.get("bound_check") or {}

    def bound_of(c: Any) -> str:   # the moments bound with the order it took (2: Cantelli's rows)
        if c.bound != "moments" or c.name not in checks:
            return c.bound
        check = checks[c.name]
        order, used = check.get("order", 2), check.get("moments_used")
        return f"{c.bound}, order {order}" + (f", {used} used at k={check['step']}" if used is not None and used < order
                                               else "")

    for o in problem.obstacles:
        values = rb["obstacles"].get(o.name)
        if values:
            worst = max(values)
            k = values.index(worst) + 1
            what = f"bound ({bound_of(o)}," if method == "moments" else f"{method} estimate ("
            table.add_row(f"{o.name} {what} max over k)", f"{digits(worst, o.risk)} (k={k})",
                          f"<= {o.risk:g}")
    if rb.get("mission") is not None:
        table.add_row("mission bound (Boole: sum over steps)", digits(rb["mission"], problem.mission_risk),
                      f"<= {problem.mission_risk:g}")
    if problem.goal is not None:
        goal = rb.get("goal")
        what = f"bound ({bound_of(problem.goal)})" if method == "moments" else f"{method} estimate"
        table.add_row(f"goal miss {what}",
                      _fmt(goal) if goal is None else digits(goal, problem.goal.risk), f"<= {problem.goal.risk:g}")
    nlp = doc["nlp"]
    carried = f", {nlp['moments']} moments" if "moments" in nlp else f", {method} method"
    table.add_row("NLP", f"{nlp['variables']} variables, {nlp['constraints']} constraints, "
                  f"{nlp['transcription']} shooting{carried}", "")
    table.add_row("IPOPT iterations", str(doc["iterations"]), "")
    if len(doc.get("starts") or []) > 1:
        table.add_row("starts", starts_summary(doc), "")
    if doc.get("coarse"):
        table.add_row("coarse start", coarse_summary(doc["coarse"]), "")
    if doc.get("low_order"):
        table.add_row(f"order-{doc['low_order']['order']} start", low_order_summary(doc["low_order"]), "")
    if doc.get("more_moments"):
        more = doc["more_moments"]
        label = f"order auto: {more.get('took', 2)} -> {more['order']} moments"
        table.add_row(label, more_moments_summary(more), "")
    if doc.get("handover"):
        table.add_row("handed over", handover_summary(doc["handover"]), "")
    t = doc["timings_s"]
    table.add_row("time (s)", f"parse {t['parse']:.2f}, compile {t['compile']:.2f}, build {t['nlp_build']:.2f}, "
                  f"solve {t['solve']:.2f}, total {t['total']:.2f}", "")
    return table


def coarse_summary(coarse: dict[str, Any]) -> str:
    line = f"{coarse['steps']} steps of {coarse['dt']:g}: {coarse['status']} in {coarse['seconds']:.2f} s"
    if coarse["status"] == "solved" and not coarse["used"]:
        line += "; its fine plan was not certified, solved from the usual starts"
    elif not coarse["used"]:
        line += "; solved from the usual starts"
    return line


def low_order_summary(low: dict[str, Any]) -> str:
    objective = f" at {low['objective']:.6g}" if low["objective"] is not None else ""
    line = f"{low['status']}{objective} from {len(low['starts'])} start(s) in {low['seconds']:.2f} s"
    if low.get("first"):
        line = "first: " + line
    if low.get("as_is"):
        return line + "; its plan is the one kept, certified at the full orders as it is"
    full = f" (full certificate for {', '.join(low['full'])} from the start)" if low.get("full") else ""
    return line + (f"; its plan, one more start{full}, gave the plan kept" if low["used"] else "")


def handover_summary(handover: dict[str, Any]) -> str:
    objective = f" at {handover['objective']:.6g}" if handover["objective"] is not None else ""
    line = f"multiple shooting certified no start; single shooting {handover['status']}{objective}"
    what = "its plan is the one kept" if handover["status"] == "solved" else "its verdict is the solve's"
    return f"{line} in {handover['seconds']:.2f} s: {what}"


def more_moments_summary(more: dict[str, Any]) -> str:
    if more["moments"] is None:
        return f"not tried: its closure needs more than 500 moments ({more['seconds']:.2f} s to find out)"
    objective = f" at {more['objective']:.6g}" if more["objective"] is not None else ""
    line = f"{more['moments']} moments: {more['status']}{objective} in {more['seconds']:.2f} s"
    return line + ("; its plan is the one kept" if more["used"] else "")


def starts_summary(doc: dict[str, Any]) -> str:
    """One line over every start: how many certified, which was kept, the spread of costs."""
    starts = doc["starts"]
    certified = [s for s in starts if s["certified"]]
    kept = starts[doc.get("start", 0)]
    line = f"{len(starts)} tried, {len(certified)} certified; kept #{kept['index'] + 1} ({kept['label']})"
    costs = [s["objective"] for s in certified if s["objective"] is not None]
    if len(costs) > 1:
        line += f"; certified costs {min(costs):.4g}..{max(costs):.4g}"
    return line


def verify_table(report: dict[str, Any]) -> Table:
    table = Table(title=f"riskplan verify: {report['problem']} ({report['samples']:,} samples, seed "
                  f"{report['seed']}, 99.9% Clopper-Pearson)", title_justify="left")
    for col in ("constraint", "worst step", "measured", "99.9% interval", "moment bound (binding step)", "bound",
                "ok"):
        table.add_column(col, justify="right" if col != "constraint" else "left")
    strict = report["strict"]
    for name, ob in report["obstacles"].items():
        constrained = [r for r in ob["steps"] if r["constrained"]]
        # the step that decides: the most hits (upper limits when judged strictly), or none
        row = max(constrained, key=lambda r: (r["ci"][1] if strict else r["measured"], -r["k"]))
        judged = row["ci"][1] if strict else row["measured"]
        ok = judged <= ob["risk"]
        bounded = [r for r in constrained if r["moment_bound"] is not None]
        binding = max(bounded, key=lambda r: (r["moment_bound"], -r["k"])) if bounded else None
        moment = f"{digits(binding['moment_bound'], ob['risk'])} (k={binding['k']})" if binding else "-"
        table.add_row(name, str(row["k"]) if row["hits"] else "none hit", f"{row['measured']:.5f}",
                      f"[{row['ci'][0]:.5f}, {row['ci'][1]:.5f}]", moment,
                      f"<= {ob['risk']:g}", "[green]yes[/]" if ok else "[red]no[/]")
    g = report.get("goal")
    if g is not None:
        judged = g["miss_ci"][1] if strict else g["miss"]
        ok = judged <= g["risk"]
        table.add_row("goal (miss)", "T", f"{g['miss']:.5f}", f"[{g['miss_ci'][0]:.5f}, {g['miss_ci'][1]:.5f}]",
                      _fmt(g["moment_bound"]) if g["moment_bound"] is None else digits(g["moment_bound"], g["risk"]),
                      f"<= {g['risk']:g}", "[green]yes[/]" if ok else "[red]no[/]")
    tr = report["trajectory_risk"]
    if tr.get("risk") is not None:  # the mission risk judges it
        judged = tr["ci"][1] if strict else tr["measured"]
        mission = tr.get("moment_bound")
        table.add_row("mission: any obstacle, any step", "", f"{tr['measured']:.5f}",
                      f"[{tr['ci'][0]:.5f}, {tr['ci'][1]:.5f}]",
                      "-" if mission is None else digits(mission, tr["risk"]),
                      f"<= {tr['risk']:g}", "[green]yes[/]" if judged <= tr["risk"] else "[red]no[/]")
    else:
        table.add_row("[dim]any obstacle, any step[/]", "", f"{tr['measured']:.5f}",
                      f"[{tr['ci'][0]:.5f}, {tr['ci'][1]:.5f}]", "", "[dim]info[/]", "")
    return table


def tightness_line(summary: dict[str, Any]) -> str:
    """One line: how far above the measured risks the bounds are, at their binding steps."""
    parts = []
    if summary["worst"] is not None:
        parts.append(f"tightness (bound / measured at the binding step): worst {summary['worst']['ratio']:.3g}x "
                     f"({summary['worst']['constraint']}), median {summary['median']:.3g}x")
    if summary["unresolved"]:
        needs = ", ".join(f"{name} ({'more than' if u['hits'] == 0 else 'about'} {u['samples_needed']:,} samples)"
                          for name, u in summary["unresolved"].items())
        parts.append(f"unresolved with these samples: {needs}")
    return "; ".join(parts) or "tightness: no bounds to compare"


def check_table(info: dict[str, Any]) -> Table:
    table = Table(title=f"riskplan check: {info['problem']}", title_justify="left")
    table.add_column("item")
    table.add_column("value", justify="right")
    for key, value in info.items():
        if key != "problem":
            table.add_row(key.replace("_", " "), str(value))
    return table
