"""From a loaded file to a validated :class:`Problem`: names, symbol classes, expressions.

Every mistake becomes an :class:`~riskplan.errors.InputError` naming the file, line, YAML
path and what to do; all independent mistakes of a file are reported together.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Self

from riskplan.distributions import Distribution
from riskplan.errors import InputError, InputErrors, Location
from riskplan.spec import expressions as ex
from riskplan.spec.loader import Document, PathKey, load_file, load_text, read_file

if TYPE_CHECKING:  # the schema (pydantic) is imported where a file is validated, not where one is read back
    from riskplan.spec.schema import ProblemFile

KNOWN = ("t", "k", "dt")
CONSTRAINT_SCOPE = "obstacles and the goal may use states, parameters, t, k, dt"

@dataclass(frozen=True)
class Expression:
    """A parsed expression and where it came from."""

    tree: ex.Tree
    text: str
    location: Location

    @property
    def symbols(self) -> set[str]:
        return ex.symbols(self.tree)

    def error(self, message: str, hint: str | None = None) -> InputError:
        return InputError(message, self.location, hint)


@dataclass(frozen=True)
class Control:
    name: str
    low: float | None
    high: float | None
    guess: float | list[float] | None


@dataclass(frozen=True)
class Constraint:
    """An obstacle (unsafe where p <= 0, at k = 1..T) or the goal (p <= 0 at k = T)."""

    name: str
    kind: str  # "obstacle" | "goal"
    p: Expression
    risk: float
    bound: str
    order: int | str = "auto"   # the moments bound's number of moments of q (4, 6, 8 or "auto")


@dataclass(kw_only=True)
class Scene:
    """What any valid file describes: states, random parameters, obstacles and goal, which is
    all a risk contour needs. A planning :class:`Problem` adds the horizon; in a file without
    one, controls, noise, initial states, dynamics and cost may be empty."""

    name: str
    file: str
    sha256: str
    states: list[str]
    controls: list[Control]
    noise: dict[str, Distribution]
    initial: dict[str, Distribution]
    parameters: dict[str, Distribution]
    dynamics: dict[str, Expression]
    obstacles: list[Constraint]
    goal: Constraint | None
    cost_stage: Expression | None
    cost_terminal: Expression | None
    bound: str
    document: Document = field(repr=False)
    mission_risk: float | None = None   # Prob(any obstacle, any step), by Boole over allocated risks
    parse_seconds: float = field(default=0.0, repr=False, compare=False)

    @property
    def control_names(self) -> list[str]:
        return [c.name for c in self.controls]

    def __repr__(self) -> str:
        """One line in a notebook: what the file declares, by name (the parsed expressions and
        distributions are the fields)."""
        horizon = f"{self.steps} steps of {self.dt:g}, " if isinstance(self, Problem) else ""
        risks = [f"{o.name} {o.risk:g}" for o in self.obstacles]
        goal = f", goal {self.goal.risk:g}" if self.goal is not None else ""
        mission = f", mission {self.mission_risk:g}" if self.mission_risk is not None else ""
        return (f"{type(self).__name__}({self.name!r} from {self.file}: {horizon}states [{', '.join(self.states)}], "
                f"controls [{', '.join(self.control_names)}], noise [{', '.join(self.noise)}], "
                f"parameters [{', '.join(self.parameters)}], obstacles [{', '.join(risks)}]{goal}{mission}, "
                f"bound {self.bound})")

    def with_bound(self, bound: str, order: int | str | None = None) -> Scene:
        """The same problem with every chance constraint bounded by ``bound`` (with the
        moments bound, of ``order`` if given, else each constraint's own)."""
        import dataclasses

        def changed(c: Constraint) -> Constraint:
            return dataclasses.replace(c, bound=bound, order=order if order is not None else c.order)

        return dataclasses.replace(self.with_constraints(changed), bound=bound)

    def with_constraints(self, changed: Callable[[Constraint], Constraint]) -> Self:
        """The same problem with ``changed`` applied to every obstacle and the goal."""
        import dataclasses

        return dataclasses.replace(self, obstacles=[changed(o) for o in self.obstacles],
                                   goal=changed(self.goal) if self.goal is not None else None)

    @property
    def constraints(self) -> list[Constraint]:
        return self.obstacles + ([self.goal] if self.goal is not None else [])

    def fingerprint(self) -> str:
        """A hash of everything the compiled moments depend on (the file's hash stays with the
        file: a problem changed in Python, ``dataclasses.replace`` with other risks, gets a
        new fingerprint)."""
        import hashlib

        def text(e: Expression | None) -> str:
            return "" if e is None else e.text

        parts = [self.sha256, repr(getattr(self, "steps", None)), repr(getattr(self, "dt", None)),
                 repr(self.states), repr([(c.name, c.low, c.high, c.guess) for c in self.controls]),
                 repr(sorted(self.noise.items())), repr(sorted(self.initial.items())),
                 repr(sorted(self.parameters.items())), repr(sorted((k, text(v)) for k, v in self.dynamics.items())),
                 repr([(c.name, c.kind, text(c.p), c.risk, c.bound, c.order) for c in self.constraints]),
                 text(self.cost_stage), text(self.cost_terminal), repr(self.mission_risk)]
        return hashlib.sha256("|".join(parts).encode()).hexdigest()


@dataclass(kw_only=True, repr=False)
class Problem(Scene):
    """A validated planning problem (every state has dynamics and an initial distribution):
    what the compiler and the Monte Carlo verifier read."""

    steps: int
    dt: float

    @property
    def times(self) -> list[float]:
        return [k * self.dt for k in range(self.steps + 1)]

    def with_horizon(self, steps: int) -> Problem:
        """The same problem over the same total time in ``steps`` steps (dt scaled; per-step
        guesses resampled at the nearest step). Its content hash differs from this one's,
        so the two never share a compile-cache entry."""
        import dataclasses
        import hashlib

        def resampled(guess: float | list[float] | None) -> float | list[float] | None:
            if not isinstance(guess, list):
                return guess
            return [guess[(k * self.steps) // steps] for k in range(steps)]

        controls = [dataclasses.replace(c, guess=resampled(c.guess)) for c in self.controls]
        sha = hashlib.sha256(f"{self.sha256}|horizon|{steps}".encode()).hexdigest()
        return dataclasses.replace(self, steps=steps, dt=self.dt * self.steps / steps, controls=controls, sha256=sha)


def planning_problem(scene: Scene) -> Problem:
    """``scene`` as a planning problem, or the error that says what it lacks."""
    if isinstance(scene, Problem):
        return scene
    missing = [key for key, ok in (("horizon", False), ("dynamics", bool(scene.dynamics)),
                                   ("initial", bool(scene.initial))) if not ok]
    raise InputError(
        f"this file describes no planning problem: missing {', '.join(missing)}",
        Location(scene.file, None, 1),
        "solve, verify and plot need horizon, dynamics and initial; contour does not",
    )


# --- building the problem ----------------------------------------------------------------------


class _Builder:
    def __init__(self, doc: Document, spec: ProblemFile):
        self.doc = doc
        self.spec = spec
        self.errors: list[InputError] = []

    def fail(self, message: str, path: PathKey, hint: str | None = None) -> None:
        self.errors.append(InputError(message, self.doc.locate(path), hint))

    def expression(self, text: str, path: PathKey, names: set[str], random: set[str],
                   where: str | None = None) -> Expression | None:
        try:
            tree = ex.parse(text, names, self.declared, where)
        except ex.ExpressionError as exc:
            self.fail(str(exc), path)
            return None
        for node in ex.walk(tree):
            if node[0] == "div" and ex.symbols(node[2]) & random:
                self.fail(
                    f"division by '{ex.to_text(node[2])}': divide only by known numbers",
                    path,
                    "states, controls, noise and parameters may not appear in a denominator",
                )
                return None
        return Expression(tree, text, self.doc.locate(path))

    def build(self) -> Scene:
        from riskplan.spec.schema import make_distribution

        spec = self.spec
        self._check_names()
        self.states = list(spec.states)
        self.declared = {}
        for group, kind in (("parameters", "a parameter"), ("noise", "a noise variable"),
                            ("controls", "a control"), ("states", "a state")):
            for name in getattr(spec, group):
                self.declared[name] = kind
        self.random = set(spec.states) | set(spec.controls) | set(spec.noise) | set(spec.parameters)
        planning = bool(spec.dynamics) or spec.horizon is not None
        if planning:
            self._check_planning()
        dynamics = self._dynamics()
        obstacles, goal = self._constraints()
        stage, terminal = self._cost()
        controls = self._controls()
        if self.errors:
            raise InputErrors(self.errors) if len(self.errors) > 1 else self.errors[0]
        fields: dict[str, Any] = dict(
            name=spec.name,
            file=self.doc.file,
            sha256=self.doc.sha256,
            states=self.states,
            controls=controls,
            noise={k: make_distribution(v) for k, v in spec.noise.items()},
            initial={k: make_distribution(v) for k, v in spec.initial.items()},
            parameters={k: make_distribution(v) for k, v in spec.parameters.items()},
            dynamics=dynamics,
            obstacles=obstacles,
            goal=goal,
            cost_stage=stage,
            cost_terminal=terminal,
            bound=spec.bound,
            document=self.doc,
            mission_risk=spec.mission_risk,
        )
        if spec.horizon is None:
            return Scene(**fields)
        return Problem(steps=spec.horizon.steps, dt=float(spec.horizon.dt), **fields)

    def _check_names(self) -> None:
        """Names are unique across states, controls, noise and parameters; dynamics and initial
        distributions belong to declared states."""
        spec = self.spec
        seen: dict[str, str] = {}
        for group in ("states", "controls", "noise", "parameters"):
            for index, name in enumerate(getattr(spec, group)):
                path: PathKey = (group, index) if group == "states" else (group, name)
                if name in seen:
                    self.fail(f"name '{name}' is declared twice (in {seen[name]} and {group})", path,
                              "names must be unique across states, controls, noise and parameters")
                seen[name] = group
        states = list(spec.states)
        for key in spec.dynamics:
            if key not in states:
                hint = ex.did_you_mean(key, states)
                self.fail(f"dynamics for unknown state '{key}'", ("dynamics", key),
                          f"did you mean '{hint}'?" if hint else f"declared states: {', '.join(states)}")
        for key in spec.initial:
            if key not in states:
                self.fail(f"initial distribution for unknown state '{key}'", ("initial", key),
                          f"declared states: {', '.join(states)}")

    def _check_planning(self) -> None:
        """A file with dynamics or a horizon is a planning problem: it needs all three."""
        spec = self.spec
        for name in spec.states:
            if name not in spec.dynamics:
                self.fail(f"state '{name}' has no dynamics", ("dynamics",), f"add 'dynamics: {{{name}: ...}}'")
            if name not in spec.initial:
                self.fail(f"state '{name}' has no initial distribution", ("initial",),
                          f"add 'initial: {{{name}: {{dist: ...}}}}'")
        if spec.horizon is None:
            self.fail("missing required key 'horizon'", (), "add 'horizon: {steps: 10, dt: 0.1}'")

    def _dynamics(self) -> dict[str, Expression]:
        spec = self.spec
        names = set(spec.states) | set(spec.controls) | set(spec.noise) | set(KNOWN)
        dynamics: dict[str, Expression] = {}
        for key, text in spec.dynamics.items():
            if key in spec.states:
                e = self.expression(text, ("dynamics", key), names, self.random,
                                    "dynamics may use states, controls, noise, t, k, dt")
                if e is not None:
                    dynamics[key] = e
        return dynamics

    def _constraints(self) -> tuple[list[Constraint], Constraint | None]:
        spec = self.spec
        names = set(spec.states) | set(spec.parameters) | set(KNOWN)
        obstacles: list[Constraint] = []
        names_used: set[str] = set()
        for index, ob in enumerate(spec.obstacles):
            name = ob.name or f"obstacle{index + 1}"
            if name in names_used:
                self.fail(f"obstacle name '{name}' is used twice", ("obstacles", index, "name"))
            names_used.add(name)
            risk = ob.risk if ob.risk is not None else spec.risk
            if risk is None:
                risk = spec.mission_risk  # each step's share is allocated, capped only by the mission's
            if risk is None:
                self.fail(f"no risk for obstacle '{name}'", ("obstacles", index),
                          "set 'risk:' on the obstacle or at the top level, or 'mission_risk:'")
            e = self.expression(ob.p, ("obstacles", index, "p"), names, self.random, CONSTRAINT_SCOPE)
            if e is not None and risk is not None:
                obstacles.append(Constraint(name, "obstacle", e, float(risk), ob.bound or spec.bound,
                                            ob.order or spec.order))
        goal = None
        if spec.goal is not None:
            risk = spec.goal.risk if spec.goal.risk is not None else spec.risk
            if risk is None:
                self.fail("no risk for the goal", ("goal",), "set 'risk:' on the goal or at the top level")
            e = self.expression(spec.goal.p, ("goal", "p"), names, self.random, CONSTRAINT_SCOPE)
            if e is not None and risk is not None:
                goal = Constraint("goal", "goal", e, float(risk), spec.goal.bound or spec.bound,
                                  spec.goal.order or spec.order)
        return obstacles, goal

    def _cost(self) -> tuple[Expression | None, Expression | None]:
        spec = self.spec
        stage = terminal = None
        if spec.cost is not None:
            if spec.cost.stage is not None:
                stage = self.expression(spec.cost.stage, ("cost", "stage"),
                                        set(spec.states) | set(spec.controls) | set(KNOWN), self.random,
                                        "a stage cost may use states, controls, t, k, dt")
            if spec.cost.terminal is not None:
                terminal = self.expression(spec.cost.terminal, ("cost", "terminal"),
                                           set(spec.states) | set(KNOWN), self.random,
                                           "a terminal cost may use states, t, k, dt")
        return stage, terminal

    def _controls(self) -> list[Control]:
        steps = self.spec.horizon.steps if self.spec.horizon else None
        out: list[Control] = []
        for name, cs in self.spec.controls.items():
            guess = cs.guess if cs else None
            if isinstance(guess, list) and steps is not None and len(guess) != steps:
                self.fail(f"guess for '{name}' has {len(guess)} numbers, the horizon has {steps} steps",
                          ("controls", name, "guess"), "give one number, or one per step")
            out.append(Control(name, cs.low if cs else None, cs.high if cs else None, guess))
        return out


def from_document(doc: Document) -> Scene:
    from pydantic import ValidationError

    from riskplan.spec.messages import pydantic_errors
    from riskplan.spec.schema import ProblemFile

    try:
        spec = ProblemFile.model_validate(doc.data)
    except ValidationError as exc:
        errors = pydantic_errors(exc, doc)
        raise (InputErrors(errors) if len(errors) > 1 else errors[0]) from None
    return _Builder(doc, spec).build()


def load_scene(path: str | Path) -> Scene:
    """A validated file, with or without a horizon (what ``contour`` reads)."""
    started = time.perf_counter()
    scene = from_document(load_file(path))
    scene.parse_seconds = time.perf_counter() - started
    return scene


def load_problem(path: str | Path) -> Problem:
    """A validated planning problem (solve, verify, plot): the file must have a horizon,
    dynamics and initial states."""
    from riskplan.spec import cache

    started = time.perf_counter()
    text = read_file(path)
    problem = cache.validated(path, text)   # a file validated before, unchanged: read back without pydantic
    if problem is None:
        problem = planning_problem(from_document(load_text(text, str(path))))
        cache.remember(path, problem)
    problem.parse_seconds = time.perf_counter() - started
    return problem


def problem_from_text(text: str, file: str = "<problem>") -> Problem:
    """A validated planning problem from YAML text; errors name ``file``."""
    started = time.perf_counter()
    problem = planning_problem(from_document(load_text(text, file)))
    problem.parse_seconds = time.perf_counter() - started
    return problem
