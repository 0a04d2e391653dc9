"""``riskplan sweep``: one problem solved over a grid of settings, each plan verified by
Monte Carlo, one CSV row per point and a plot of cost against risk level.

A point changes the problem file's data (``risk``, ``mission_risk``, ``horizon.steps``,
``goal.risk``, ``obstacles.NAME.risk``) or the solve's options (``bound``, ``order``,
``method``), and is validated
like a file. Points run in forked processes (``--jobs``), each with one process for its own
starts and Monte Carlo, so the two never oversubscribe the cores; the rows do not depend on
the number of processes.
"""

from __future__ import annotations

import copy
import csv
import hashlib
import io
import itertools
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from riskplan.errors import InputError, Location, RiskplanError
from riskplan.options import SolveOptions
from riskplan.parallel import run_indexed
from riskplan.spec.loader import Document, load_file
from riskplan.status import Status

KEYS = ("risk", "bound", "order", "method", "mission_risk", "horizon.steps", "goal.risk", "obstacles.NAME.risk")


@dataclass(frozen=True)
class Axis:
    key: str
    values: tuple[Any, ...]


def parse_settings(settings: list[str], doc: Document) -> list[Axis]:
    """``--set key=v1,v2`` options as axes; unknown keys and values are exit 2."""
    from riskplan.bounds import BOUNDS
    from riskplan.methods import METHODS

    names = [o.get("name") or f"obstacle{i + 1}" for i, o in enumerate(doc.data.get("obstacles") or [])
             if isinstance(o, dict)]
    allowed = [k for k in KEYS if k != "obstacles.NAME.risk"] + [f"obstacles.{n}.risk" for n in names]
    axes = []
    for text in settings:
        key, sep, values = text.partition("=")
        key = key.strip()
        if not sep or not values.strip():
            raise InputError(f"--set takes key=value1,value2 (got '{text}')")
        if key not in allowed:
            raise InputError(f"--set: unknown key '{key}'", hint="keys: " + ", ".join(allowed))
        parts = [v.strip() for v in values.split(",") if v.strip()]
        if key in ("bound", "method"):
            choices = BOUNDS if key == "bound" else METHODS
            bad = [v for v in parts if v not in choices]
            if bad:
                raise InputError(f"--set {key}: unknown {key} '{bad[0]}'", hint=f"{key}s: " + ", ".join(choices))
            axes.append(Axis(key, tuple(parts)))
            continue
        if key == "order":
            bad = [v for v in parts if v not in ("4", "6", "8", "auto")]
            if bad:
                raise InputError(f"--set order: '{bad[0]}' is not 4, 6, 8 or auto")
            axes.append(Axis(key, tuple(v if v == "auto" else int(v) for v in parts)))
            continue
        try:
            numbers = tuple(int(v) if key == "horizon.steps" else float(v) for v in parts)
        except ValueError:
            raise InputError(f"--set {key}: '{values}' are not numbers") from None
        axes.append(Axis(key, numbers))
    if not axes:
        raise InputError("sweep needs at least one --set key=value1,value2", hint="keys: " + ", ".join(allowed))
    return axes


def points(axes: list[Axis]) -> list[dict[str, Any]]:
    return [dict(zip([a.key for a in axes], combo)) for combo in itertools.product(*[a.values for a in axes])]


def point_document(doc: Document, point: dict[str, Any]) -> Document:
    """The file's data with the point's settings (``bound`` is a solve option, not data)."""
    data = copy.deepcopy(doc.data)
    for key, value in point.items():
        if key in ("bound", "order", "method"):
            continue
        if key == "horizon.steps":
            horizon = data.setdefault("horizon", {})
            total = float(horizon["steps"]) * float(horizon["dt"]) if "dt" in horizon and "steps" in horizon else None
            horizon["steps"] = value
            if total is not None:
                horizon["dt"] = total / value  # the same total time, finer steps
        elif key == "goal.risk":
            data.setdefault("goal", {})["risk"] = value
        elif key.startswith("obstacles."):
            name = key.split(".")[1]
            for i, o in enumerate(data.get("obstacles") or []):
                if (o.get("name") or f"obstacle{i + 1}") == name:
                    o["risk"] = value
        else:
            data[key] = value
    label = _label(point)
    digest = hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()
    return Document(data=data, file=f"{doc.file} [{label}]", sha256=digest, lines=doc.lines)


def run(path: str | Path, settings: list[str], samples: int, seed: int, jobs: int | None,
        say: Callable[[str], None], scheduler: str | None = None) -> tuple[list[Axis], list[dict[str, Any]]]:
    """Every point solved and verified; rows in grid order. With a Dask ``scheduler`` the
    points are solved in local processes and their plans verified on it, one after another."""
    doc = load_file(path)
    axes = parse_settings(settings, doc)
    grid = points(axes)
    if scheduler is not None:
        from riskplan.verify.distributed import check_address

        check_address(scheduler)
    task = _Task(doc, grid, 0 if scheduler else samples, seed, keep_plan=scheduler is not None)
    rows = run_indexed(task.run, len(grid), jobs, say, "point", lambda i: _label(grid[i]))
    if scheduler is not None and samples:
        _verify_on(scheduler, doc, grid, rows, samples, seed, say)
    return axes, rows


def _verify_on(scheduler: str, doc: Document, grid: list[dict[str, Any]], rows: list[dict[str, Any]],
               samples: int, seed: int, say: Callable[[str], None]) -> None:
    import numpy as np

    from riskplan.spec.problem import from_document, planning_problem
    from riskplan.verify.distributed import open_scheduler
    from riskplan.verify.montecarlo import simulate

    with open_scheduler(scheduler) as cluster:
        for i, row in enumerate(rows):
            plan = row.pop("_controls", None)
            if plan is None:
                continue
            say(f"point {i + 1}/{len(rows)}: Monte Carlo on {scheduler}")
            problem = planning_problem(from_document(point_document(doc, grid[i])))
            counts, _ = simulate(problem, np.asarray(plan), samples, seed, scheduler=cluster)
            row.update(_measured(counts))


def _measured(counts: Any) -> dict[str, Any]:
    n = counts.samples
    return {"worst_measured": max((float(h[1:].max()) / n for h in counts.obstacle_hits.values()), default=None),
            "trajectory_measured": counts.trajectory_hits / n,
            "goal_miss_measured": None if counts.goal_reached is None else 1 - counts.goal_reached / n}


def _label(point: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v}" for k, v in point.items())


@dataclass
class _Task:
    doc: Document
    grid: list[dict[str, Any]]
    samples: int
    seed: int
    keep_plan: bool = False   # the row carries the plan's controls (for a Monte Carlo elsewhere)

    def run(self, index: int) -> dict[str, Any]:
        from riskplan import pipeline
        from riskplan.spec.problem import from_document, planning_problem
        from riskplan.verify.montecarlo import simulate

        point = self.grid[index]
        row: dict[str, Any] = dict(point)
        started = time.perf_counter()
        try:
            problem = planning_problem(from_document(point_document(self.doc, point)))
            options = SolveOptions(jobs=1, bound=point.get("bound"), order=point.get("order"),
                                   method=point.get("method", "moments"))
            run = pipeline.solve_problem(problem, options)
        except RiskplanError as exc:
            row.update(status="invalid", error=str(exc).splitlines()[0])
            return row
        document = run.document
        row.update(status=str(document["status"]), certified=bool(document.get("certified")),
                   cost=document.get("objective"), solve_s=round(time.perf_counter() - started, 3))
        bounds = document["risk_bounds"]
        row["worst_bound"] = max((max(v) for v in bounds["obstacles"].values()), default=None)
        row["goal_bound"] = bounds.get("goal")
        if document["status"] == Status.SOLVED and self.samples:
            counts, _ = simulate(run.problem, run.result.controls, self.samples, self.seed, workers=1)
            row.update(_measured(counts))
        if document["status"] == Status.SOLVED and self.keep_plan:
            row["_controls"] = run.result.controls.tolist()
        return row


COLUMNS = ("status", "certified", "cost", "solve_s", "worst_bound", "worst_measured", "trajectory_measured",
           "goal_bound", "goal_miss_measured", "error")


def rows_csv(axes: list[Axis], rows: list[dict[str, Any]]) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    header = [a.key for a in axes] + list(COLUMNS)
    writer.writerow(header)
    for row in rows:
        writer.writerow(["" if row.get(k) is None else _cell(row.get(k)) for k in header])
    return out.getvalue()


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


def plot(axes: list[Axis], rows: list[dict[str, Any]], output: str, title: str) -> None:
    """Cost against the first numeric key, one line per combination of the others."""
    from riskplan.report.plots import _pyplot

    plt = _pyplot()
    numeric = [a for a in axes if a.key not in ("bound", "method", "order")]
    if not numeric:
        raise InputError("the plot needs a numeric key (a risk or horizon.steps) among the --set keys",
                         Location(None, None))
    x_axis = numeric[0]
    others = [a for a in axes if a is not x_axis]
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for combo in itertools.product(*[a.values for a in others]):
        fixed = dict(zip([a.key for a in others], combo))
        line = [r for r in rows if all(r[k] == v for k, v in fixed.items())]
        xs = [r[x_axis.key] for r in line if r.get("status") == Status.SOLVED and r.get("cost") is not None]
        ys = [r["cost"] for r in line if r.get("status") == Status.SOLVED and r.get("cost") is not None]
        label = _label(fixed) or "cost"
        ax.plot(xs, ys, "o-", label=label)
        for r in line:
            if r.get("status") != Status.SOLVED:
                ax.plot([r[x_axis.key]], [ax.get_ylim()[1]], "x", color="0.4")
    ax.set_xlabel(x_axis.key)
    ax.set_ylabel("cost (solved plans)")
    if x_axis.key != "horizon.steps":
        ax.set_xscale("log")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(output, dpi=150)
    plt.close(fig)
