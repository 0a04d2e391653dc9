"""The scenario baseline: plan against N drawn samples of the uncertainty.

N scenarios of the initial state, the parameters and every step's noise are drawn (seeded,
from a stream of their own, never the one ``verify`` draws from); each is simulated through
the true dynamics as a function of the controls. A chance constraint Prob(L > 0) <= delta
(L = -q for an obstacle, L = q for the goal) is imposed on the scenarios through its
conditional value at risk, the smallest convex surrogate (Rockafellar and Uryasev 2000):

    tau + (1 / (N delta)) sum_i max(0, L_i - tau) <= 0,

with tau and the N terms max(0, .) as slack variables, so that IPOPT sees smooth rows.
It implies that at most a fraction delta of the scenarios violate the constraint, and is
stricter: it also weighs how far they do. The expected cost is the scenarios' mean. Nothing
here bounds the true risk: N scenarios say little about risks near 1/N and below.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from riskplan.methods import DEFAULT_SCENARIOS
from riskplan.methods.base import FEASIBILITY_TOLERANCE, BaselineProgram, Symbols, control_bounds, per_step_risks
from riskplan.spec.problem import Problem

#: the scenarios' stream: SeedSequence([seed, STREAM]), apart from verify's SeedSequence(seed)
STREAM = 0x5CE7


def draw(problem: Problem, n: int, seed: int) -> dict[str, np.ndarray]:
    """Initial states (n_states, N), parameters (n_params, N) and noise (T, n_noise, N)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, STREAM]))
    x0 = np.array([problem.initial[s].sample(rng, n) for s in problem.states]).reshape(len(problem.states), n)
    theta = np.array([d.sample(rng, n) for d in problem.parameters.values()]).reshape(len(problem.parameters), n)
    noise = np.array([[d.sample(rng, n) for d in problem.noise.values()] for _ in range(problem.steps)])
    return {"x0": x0, "theta": theta, "noise": noise.reshape(problem.steps, len(problem.noise), n)}


def _losses(problem: Problem, sym: Symbols, U: ca.MX, drawn: dict[str, np.ndarray], n: int):
    """Each scenario's losses (rows: obstacle-steps k-major, then the goal; L > 0 is a
    violation) and the scenarios' mean cost, as expressions in the controls."""
    T, nu, dt = problem.steps, len(problem.controls), problem.dt
    f = sym.dynamics().map(n)
    qs = [sym.constraint(o.p.tree).map(n) for o in problem.obstacles]
    stage = sym.cost(problem.cost_stage.tree) if problem.cost_stage else None
    terminal = sym.cost(problem.cost_terminal.tree) if problem.cost_terminal else None
    theta = ca.DM(drawn["theta"])
    X: Any = ca.DM(drawn["x0"])
    cost: Any = 0
    losses = []
    for k in range(T):
        u = U[k * nu:(k + 1) * nu]
        if stage is not None:
            cost = cost + ca.sum2(stage.map(n)(X, ca.repmat(u, 1, n), k * dt, k)) / n
        X = f(X, ca.repmat(u, 1, n), ca.DM(drawn["noise"][k]), k * dt, k)
        losses += [-q(X, theta, (k + 1) * dt, k + 1) for q in qs]
    if terminal is not None:
        cost = cost + ca.sum2(terminal.map(n)(X, ca.DM.zeros(nu, n), T * dt, T)) / n
    if problem.goal is not None:
        losses.append(sym.constraint(problem.goal.p.tree).map(n)(X, theta, T * dt, T))
    return losses, cost


def program(problem: Problem, scenarios: int = DEFAULT_SCENARIOS, seed: int = 0, **_: Any) -> BaselineProgram:
    n = scenarios
    sym = Symbols(problem)
    T, nu = problem.steps, len(problem.controls)
    U = ca.MX.sym("U", T * nu)
    losses, cost = _losses(problem, sym, U, draw(problem, n, seed), n)
    risks = per_step_risks(problem)
    deltas = [risks[o.name] for _ in range(T) for o in problem.obstacles]
    if problem.goal is not None:
        deltas.append(problem.goal.risk)
    m = len(losses)
    tau = ca.MX.sym("tau", m)
    slack = ca.MX.sym("s", n, m)
    L = ca.vertcat(*losses).T if losses else ca.MX(n, 0)   # (N, m)
    rows = []
    for j in range(m):
        rows.append(slack[:, j] - L[:, j] + tau[j])                      # s >= L - tau
        rows.append(-(tau[j] + ca.sum1(slack[:, j]) / (n * deltas[j])))  # CVaR <= 0
    g = ca.vertcat(*rows) if rows else ca.MX(0, 1)
    loss_fn = ca.Function("losses", [U], [L])
    lbx, ubx = control_bounds(problem)
    extra_lo = np.concatenate([np.full(m, -np.inf), np.zeros(n * m)])
    extra_hi = np.full(m + n * m, np.inf)

    def values(x: np.ndarray) -> np.ndarray:
        return np.asarray(loss_fn(x[: T * nu]), dtype=float).reshape(n, m)

    def extra_start(u: np.ndarray) -> np.ndarray:
        """tau at each row's value at risk, the slacks at what is left above it."""
        Lv = values(u)
        t0 = np.array([np.quantile(Lv[:, j], 1.0 - deltas[j]) for j in range(m)]) if m else np.zeros(0)
        s0 = np.maximum(Lv - t0, 0.0)
        return np.concatenate([t0, s0.T.ravel()])

    def estimate(x: np.ndarray) -> dict[str, Any]:
        """The fraction of scenarios that violate each constraint: beyond the rows' tolerance,
        so that the scenarios the optimum rests on (L = 0 to rounding) do not count."""
        Lv = values(x)
        frac = (Lv > FEASIBILITY_TOLERANCE * np.abs(Lv).mean(axis=0)).mean(axis=0)
        n_obs = len(problem.obstacles)
        per = frac[: T * n_obs].reshape(T, n_obs)
        out: dict[str, Any] = {"obstacles": {o.name: per[:, i].tolist() for i, o in enumerate(problem.obstacles)}}
        if problem.goal is not None:
            out["goal"] = float(frac[-1])
        return out

    def scales(x: np.ndarray) -> np.ndarray:
        spread = np.abs(values(x)).mean(axis=0) if m else np.zeros(0)
        return np.concatenate([np.repeat(spread, n).reshape(m, n), spread[:, None]], axis=1).ravel()

    return BaselineProgram(
        x=ca.vertcat(U, tau, ca.vec(slack)), f=cost if isinstance(cost, ca.MX) else ca.MX(cost), g=g,
        lbg=np.zeros(g.numel()), ubg=np.full(g.numel(), np.inf),
        lbx=np.concatenate([lbx, extra_lo]), ubx=np.concatenate([ubx, extra_hi]),
        n_controls=nu, steps=T, extra_start=extra_start, estimate=estimate, scale=scales)
