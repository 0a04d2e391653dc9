"""The public Python API: what the CLI stands on, for scripts and notebooks.

>>> import riskplan
>>> problem = riskplan.load_problem("problems/underwater_feasible.yaml")
>>> solution = riskplan.solve(problem)
>>> print(solution.status, round(solution.objective, 2))
solved 19.15
>>> report = riskplan.verify(problem, solution, samples=100_000)
>>> report.passed
True

Results are typed: :class:`Solution` and :class:`Report` carry the fields of the JSON
documents (``to_json()`` writes exactly what the CLI writes), and controls come as a numpy
array of shape (T, n_controls) and by name.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from riskplan import interrupts
from riskplan.errors import InputError, Location
from riskplan.options import SolveOptions, check_whole
from riskplan.spec import Problem, problem_from_text
from riskplan.spec import load_problem as _load_problem
from riskplan.status import Status


def load_problem(path: str | Path) -> Problem:
    """Read and validate a problem file; errors name the file, line and YAML path."""
    return _load_problem(path)


def parse_problem(text: str, name: str = "<string>") -> Problem:
    """Validate a problem given as YAML text; errors name ``<string>:line``."""
    return problem_from_text(text, name)


@dataclass
class Solution:
    """A plan and what riskplan says of it: the solution JSON as an object."""

    status: Status
    solver_status: str
    objective: float | None
    controls: np.ndarray                  # (T, n_controls), k = 0..T-1
    control_names: list[str]
    risk_bounds: dict[str, Any]           # {"obstacles": {name: [T bounds]}, "goal": bound}
    message: str = ""
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)   # what the compiler chose and why
    bound_check: dict[str, Any] | None = None
    starts: list[dict[str, Any]] = field(default_factory=list)   # every start: label, objective, certified...
    start: int = 0                        # the index of the start whose plan was kept
    document: dict[str, Any] = field(default_factory=dict, repr=False)
    run: Any = field(default=None, repr=False, compare=False)   # the pipeline's run, for writing outputs

    @property
    def solved(self) -> bool:
        return self.status is Status.SOLVED

    @property
    def controls_by_name(self) -> dict[str, np.ndarray]:
        return {name: self.controls[:, i] for i, name in enumerate(self.control_names)}

    def control(self, name: str) -> np.ndarray:
        return self.controls_by_name[name]

    def to_json(self) -> str:
        from riskplan.report.files import dumps

        return dumps(self.document)

    def __repr__(self) -> str:
        """One screen in a notebook: the verdict, the cost, the plan's shape and each bound at
        its binding step against its risk (the whole document is ``to_json()``)."""
        objective = "none" if self.objective is None else f"{self.objective:.6g}"
        parts = [f"status={str(self.status)!r}", f"objective={objective}",
                 f"controls={self.controls.shape[0]} steps x [{', '.join(self.control_names)}]"]
        for name, check in (self.bound_check or {}).items():
            if isinstance(check, dict) and "upper" in check:
                at = f" at k={check['step']}" if check.get("step") is not None else ""
                parts.append(f"{name} {check['upper']:.3g}{at} (risk {check['risk']:g})")
            elif isinstance(check, dict) and "bound" in check and "risk" in check:   # the mission's
                parts.append(f"{name} {check['bound']:.3g} (risk {check['risk']:g})")
        if self.warnings:
            parts.append(f"{len(self.warnings)} warning{'s' if len(self.warnings) > 1 else ''}")
        return "Solution(" + ", ".join(parts) + ")"

    @classmethod
    def from_document(cls, document: dict[str, Any]) -> Solution:
        if not isinstance(document, dict) or not isinstance(document.get("controls"), dict):
            raise InputError("a solution needs 'controls': {name: [T numbers]}", Location("<solution>"))
        names = list(document["controls"])
        columns = [np.asarray(document["controls"][n], dtype=float) for n in names]
        controls = np.column_stack(columns) if columns else np.zeros((0, 0))
        return cls(
            status=Status(document.get("status", Status.SOLVED)), solver_status=str(document.get("solver_status", "")),
            objective=document.get("objective"), controls=controls, control_names=names,
            risk_bounds=document.get("risk_bounds") or {}, message=document.get("message") or "",
            warnings=list(document.get("warnings") or []), notes=list(document.get("notes") or []),
            bound_check=document.get("bound_check"), starts=list(document.get("starts") or []),
            start=int(document.get("start", 0)), document=document,
        )

    @classmethod
    def from_json(cls, text: str | bytes) -> Solution:
        try:
            document = json.loads(text)
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"not a JSON document: {exc}", Location("<solution>")) from None
        return cls.from_document(document)


@dataclass
class Report:
    """What Monte Carlo measured against every bound: the verify report as an object."""

    passed: bool
    failures: list[str]
    samples: int
    seed: int
    obstacles: dict[str, Any]
    goal: dict[str, Any] | None
    trajectory_risk: dict[str, Any]
    resolution: float
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    document: dict[str, Any] = field(default_factory=dict, repr=False)

    def worst_measured(self, obstacle: str) -> float:
        return float(self.obstacles[obstacle]["max_measured"])

    def __repr__(self) -> str:
        """One screen in a notebook: the verdict and each measured risk at its worst step
        (the whole report is ``to_json()``)."""
        parts = [f"passed={self.passed}", f"samples={self.samples:,}", f"seed={self.seed}"]
        for name, o in self.obstacles.items():
            worst = o.get("max_measured", float("nan"))
            where = "not hit" if worst == 0 else f"{worst:.3g} at k={o.get('max_step')}"
            parts.append(f"{name} {where} (risk {o.get('risk')})")
        if self.goal is not None:
            parts.append(f"goal miss {self.goal.get('miss', float('nan')):.3g} (risk {self.goal.get('risk')})")
        parts.append(f"any obstacle, any step {self.trajectory_risk.get('measured', float('nan')):.3g}")
        if self.failures:
            parts.append(f"{len(self.failures)} failure{'s' if len(self.failures) > 1 else ''}")
        return "Report(" + ", ".join(parts) + ")"

    def to_json(self) -> str:
        from riskplan.report.files import dumps

        return dumps(self.document)

    @classmethod
    def from_document(cls, document: dict[str, Any]) -> Report:
        return cls(
            passed=bool(document["passed"]), failures=list(document["failures"]), samples=int(document["samples"]),
            seed=int(document["seed"]), obstacles=document["obstacles"], goal=document.get("goal"),
            trajectory_risk=document["trajectory_risk"], resolution=float(document["resolution"]),
            warnings=list(document.get("warnings") or []), notes=list(document.get("notes") or []),
            document=document,
        )


def solve(problem: Problem, *, transcription: str = "auto", min_risk: bool = False, max_iter: int = 1000,
          starts: int | None = None, seed: int = 0, jobs: int | None = None, bound: str | None = None,
          order: int | str | None = None, cache: bool = True, coarse: bool = True, method: str = "moments",
          scenarios: int | None = None, progress: Callable[[str], None] | None = None,
          verbose: bool = False) -> Solution:
    """Compile ``problem`` into its moment NLP, solve it and certify the result. Never raises
    for an infeasible or failed solve: ``status`` says what happened (``run`` keeps what the
    CLI needs to write its outputs). ``starts``, ``seed`` and ``jobs``: see
    :class:`riskplan.options.SolveOptions`; the plan depends on the first two, not on ``jobs``.
    ``coarse``: a horizon of 40 steps or more starts from the plan of the same problem in
    10 steps (see :mod:`riskplan.solve.coarse`). ``method`` 'gaussian' or 'scenario' plans with
    a baseline that certifies nothing (``scenarios``: its samples; see :mod:`riskplan.methods`)."""
    from riskplan import pipeline

    options = SolveOptions(transcription=transcription, max_iter=max_iter, starts=starts, seed=seed, jobs=jobs,
                           verbose=verbose, bound=bound, order=order, coarse=coarse, method=method,
                           scenarios=scenarios)
    if min_risk and method != "moments":
        raise InputError(f"--min-risk searches the risks the moment bounds certify; the {method} method certifies "
                         "nothing", hint="drop --min-risk, or use --method moments")
    with interrupts.recording():
        run = pipeline.solve_problem(problem, options, progress=progress, use_cache=cache,
                                     two_moments_only=min_risk)
        if min_risk:
            if progress is not None:
                progress("finding the smallest certifiable risks")
            from riskplan.minrisk import add_min_risk

            add_min_risk(run, verbose)
    solution = Solution.from_document(run.document)
    solution.message = run.result.message
    solution.run = run
    return solution


def verify(problem: Problem, solution: Solution | dict[str, Any] | np.ndarray, *, samples: int = 1_000_000,
           seed: int = 0, strict: bool = False, progress: Callable[[int], None] | None = None,
           scheduler: str | None = None) -> Report:
    """Simulate the true stochastic system under the plan and judge every risk. ``solution``
    is a :class:`Solution`, a solution document, or a control array of shape (T, n_controls)
    (a plan from elsewhere: judged as solved). ``scheduler``: 'local' or tcp://HOST:PORT runs the
    Monte Carlo on Dask, with the same counts."""
    from riskplan import pipeline

    check_whole("samples", samples, 1)
    check_whole("seed", seed, 0)
    document = _solution_document(problem, solution)
    with interrupts.recording():
        report = pipeline.verify_problem(problem, document, samples, seed, strict, progress, scheduler=scheduler)
    return Report.from_document(report)


def _solution_document(problem: Problem, solution: Solution | dict[str, Any] | np.ndarray) -> dict[str, Any]:
    if isinstance(solution, Solution):
        return solution.document
    if isinstance(solution, dict):
        return solution
    shape = (problem.steps, len(problem.controls))
    try:
        controls = np.asarray(solution, dtype=float).reshape(shape)
    except (TypeError, ValueError):
        given = np.shape(solution) if not isinstance(solution, str) else "a string"
        raise InputError(f"the controls must be an array of shape {shape} (steps, controls), got {given} "
                         "or values that are not numbers", hint="columns in the order of the file's "
                         "controls: " + ", ".join(c.name for c in problem.controls)) from None
    by_name = {c.name: controls[:, i].tolist() for i, c in enumerate(problem.controls)}
    return {"status": Status.SOLVED.value, "controls": by_name}
