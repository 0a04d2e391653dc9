"""The deterministic twin's program: noise and parameters at their means, steered into the
goal (phase 1's start) and, for multi-start, through waypoints past an obstacle."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from riskplan.compile.model import CompiledSystem
from riskplan.nlp.steps import control_bounds
from riskplan.nlp.transcription import Program
from riskplan.spec.expressions import evaluate


def nominal_program(system: CompiledSystem, guess: np.ndarray, regularization: float = 1e-3,
                    waypoints: list[Waypoint] | None = None) -> Program:
    """The deterministic twin (noise and parameters at their means, initial state at its
    mean) steered into the goal: minimise p_goal(x_T) plus a small control penalty. Its
    landscape is that of a low-degree polynomial, so it gives phase 1 a good start. With
    ``waypoints`` the twin is also pulled through each (squared distance in units of the
    waypoint's length): how multi-start steers it past one side of an obstacle."""
    nominal = system.nominal
    T, nu = system.steps, len(system.controls)
    U = ca.SX.sym("u", T * nu)
    Um = ca.reshape(U, nu, T)
    state = {s: ca.SX(v) for s, v in nominal["initial"].items()}
    pull = ca.SX(0)
    wanted: dict[int, list[Waypoint]] = {w.step: [] for w in waypoints or []}
    for w in waypoints or []:
        wanted[w.step].append(w)
    for k in range(T):
        env = {"t": k * system.dt, "k": float(k), "dt": system.dt, **nominal["noise"], **state}
        env.update({c["name"]: Um[i, k] for i, c in enumerate(system.controls)})
        state = {s: evaluate(tree, env, ca.sin, ca.cos) for s, tree in nominal["dynamics"].items()}
        for w in wanted.get(k + 1, []):
            for name, target in zip(w.states, w.target):
                pull += ((state[name] - target) / w.length) ** 2
    f = pull
    if nominal["goal"] is not None:
        env = {"t": T * system.dt, "k": float(T), "dt": system.dt, **nominal["parameters"], **state}
        goal = evaluate(nominal["goal"], env, ca.sin, ca.cos)
        start = {**env, **{s: v for s, v in nominal["initial"].items()}}
        scale = max(abs(float(evaluate(nominal["goal"], start, np.sin, np.cos))), 1e-6)
        f = f + goal / scale
    f = f + regularization * ca.sumsqr(U - ca.DM(guess.ravel())) / max(T * nu, 1)
    lbx, ubx = control_bounds(system)
    return Program("single", U, f, ca.SX(0, 1), lbx, ubx, np.zeros(0), np.zeros(0), guess.ravel(), [], nu, T)


@dataclass(frozen=True)
class Waypoint:
    """A point the deterministic twin is pulled through: ``states`` at ``step`` near
    ``target``, distances measured in units of ``length``."""

    step: int
    states: tuple[str, ...]
    target: tuple[float, ...]
    length: float
