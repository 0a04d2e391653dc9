"""The Gaussian baseline: what chance-constrained planners commonly do.

The mean is propagated through the dynamics at the mean (noise at its mean), the covariance
through their linearization, P' = A P A' + B S B' (A = df/dx, B = df/dw, S the noise
covariance); the state is then taken to be Gaussian, and each chance constraint
Prob(q <= 0) <= delta becomes E[q] >= z(delta) sd(q) with q linearized at the mean
(sd(q)^2 = grad_x q' P grad_x q + grad_theta q' S_theta grad_theta q) and z(delta) the
standard normal quantile at 1 - delta. The expected cost is the cost at the mean plus half
the trace of its Hessian times P (exact for a cost quadratic in the states). Nothing here
bounds the true risk: where the noise is not Gaussian, or the dynamics not linear, the
true risk may exceed delta.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np
from scipy.special import ndtr, ndtri

from riskplan.methods.base import BaselineProgram, Symbols, control_bounds, per_step_risks
from riskplan.spec.problem import Problem

#: added to a variance under the square root (its derivative is unbounded at 0)
VARIANCE_FLOOR = 1e-24
#: each row aims this fraction below its risk, so that IPOPT's tolerance keeps it within
MARGIN = 1e-4


def quantile(risk: float) -> float:
    """z with Prob(N(0, 1) > z) = risk, a little inside it (see MARGIN)."""
    return float(ndtri(1.0 - risk * (1.0 - MARGIN)))


def _means_and_variances(dists: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    means = np.array([d.mean for d in dists.values()], dtype=float)
    stds = np.array([d.std for d in dists.values()], dtype=float)
    return means, stds**2


def _propagation(sym: Symbols) -> ca.Function:
    """(mean, covariance, u, t, k) -> the next step's (mean, covariance)."""
    p = sym.problem
    n = len(p.states)
    f = sym.dynamics()
    w_mean, w_var = _means_and_variances(p.noise)
    mean = ca.SX.sym("mean", n)
    cov = ca.SX.sym("cov", n, n)
    out = f(mean, sym.u, ca.DM(w_mean), sym.t, sym.k)
    x_next = f(sym.x, sym.u, sym.w, sym.t, sym.k)
    A = ca.substitute(ca.jacobian(x_next, sym.x), ca.vertcat(sym.x, sym.w), ca.vertcat(mean, ca.DM(w_mean)))
    B = ca.substitute(ca.jacobian(x_next, sym.w), ca.vertcat(sym.x, sym.w), ca.vertcat(mean, ca.DM(w_mean)))
    cov_next = A @ cov @ A.T + B @ ca.diag(ca.DM(w_var)) @ B.T
    return ca.Function("propagate", [mean, cov, sym.u, sym.t, sym.k], [out, 0.5 * (cov_next + cov_next.T)])


def _moments_of(sym: Symbols, tree: Any) -> ca.Function:
    """(mean, covariance, t, k) -> the linearized E[q] and Var(q)."""
    p = sym.problem
    n = len(p.states)
    th_mean, th_var = _means_and_variances(p.parameters)
    q = sym.constraint(tree)(sym.x, sym.theta, sym.t, sym.k)
    mean = ca.SX.sym("mean", n)
    cov = ca.SX.sym("cov", n, n)
    at = (ca.vertcat(sym.x, sym.theta), ca.vertcat(mean, ca.DM(th_mean)))
    gx = ca.substitute(ca.jacobian(q, sym.x), *at)
    var = gx @ cov @ gx.T
    if p.parameters:
        gt = ca.substitute(ca.jacobian(q, sym.theta), *at)
        var = var + gt @ ca.diag(ca.DM(th_var)) @ gt.T
    return ca.Function("q_moments", [mean, cov, sym.t, sym.k], [ca.substitute(q, *at), var])


def _expected_cost(sym: Symbols, tree: Any | None) -> ca.Function | None:
    """(mean, covariance, u, t, k) -> c(mean) + tr(Hessian P) / 2."""
    c = sym.cost(tree)
    if c is None:
        return None
    n = len(sym.problem.states)
    mean = ca.SX.sym("mean", n)
    cov = ca.SX.sym("cov", n, n)
    value = c(sym.x, sym.u, sym.t, sym.k)
    hess = ca.hessian(value, sym.x)[0]
    expected = ca.substitute(value + 0.5 * ca.trace(hess @ cov), sym.x, mean)
    return ca.Function("expected_cost", [mean, cov, sym.u, sym.t, sym.k], [expected])


def program(problem: Problem, **_: Any) -> BaselineProgram:
    sym = Symbols(problem)
    T, nu = problem.steps, len(problem.controls)
    dt = problem.dt
    U = ca.SX.sym("U", T * nu)
    x_mean, x_var = _means_and_variances(problem.initial)
    mean: Any = ca.DM(x_mean)
    cov: Any = ca.diag(ca.DM(x_var))
    step = _propagation(sym)
    stage = _expected_cost(sym, problem.cost_stage.tree if problem.cost_stage else None)
    terminal = _expected_cost(sym, problem.cost_terminal.tree if problem.cost_terminal else None)
    obstacles = [(o, _moments_of(sym, o.p.tree)) for o in problem.obstacles]
    risks = per_step_risks(problem)
    cost: Any = 0
    rows, q_means, q_vars = [], [], []
    for k in range(T):
        u = U[k * nu:(k + 1) * nu]
        if stage is not None:
            cost = cost + stage(mean, cov, u, k * dt, k)
        mean, cov = step(mean, cov, u, k * dt, k)
        for o, moments in obstacles:
            m, v = moments(mean, cov, (k + 1) * dt, k + 1)
            rows.append(m - quantile(risks[o.name]) * ca.sqrt(v + VARIANCE_FLOOR))
            q_means.append(m)
            q_vars.append(v)
    if terminal is not None:
        cost = cost + terminal(mean, cov, ca.DM.zeros(nu), T * dt, T)
    if problem.goal is not None:
        m, v = _moments_of(sym, problem.goal.p.tree)(mean, cov, T * dt, T)
        rows.append(-m - quantile(problem.goal.risk) * ca.sqrt(v + VARIANCE_FLOOR))
        q_means.append(-m)
        q_vars.append(v)
    g = ca.vertcat(*rows) if rows else ca.SX(0, 1)
    stats = ca.Function("stats", [U], [ca.vertcat(*q_means), ca.vertcat(*q_vars)] if rows
                        else [ca.SX(0, 1), ca.SX(0, 1)])
    lbx, ubx = control_bounds(problem)

    def estimate(x: np.ndarray) -> dict[str, Any]:
        """Prob(q <= 0) under the Gaussian model, per obstacle and step, and of missing the goal."""
        m, v = (np.asarray(a, dtype=float).ravel() for a in stats(x[: T * nu]))
        with np.errstate(divide="ignore", invalid="ignore"):
            risk = np.where(v > 0, ndtr(-m / np.sqrt(np.maximum(v, 0.0))), (m <= 0).astype(float))
        n_obs = len(obstacles)
        per = risk[: T * n_obs].reshape(T, n_obs) if n_obs else np.zeros((T, 0))
        out: dict[str, Any] = {"obstacles": {o.name: per[:, i].tolist() for i, (o, _) in enumerate(obstacles)}}
        if problem.goal is not None:
            out["goal"] = float(risk[-1])
        return out

    def scales(x: np.ndarray) -> np.ndarray:
        m, v = (np.asarray(a, dtype=float).ravel() for a in stats(x[: T * nu]))
        return np.abs(m) + np.sqrt(np.maximum(v, 0.0))

    prog = BaselineProgram(x=U, f=ca.SX(cost) if not isinstance(cost, ca.SX) else cost, g=g,
                           lbg=np.zeros(g.numel()), ubg=np.full(g.numel(), np.inf), lbx=lbx, ubx=ubx,
                           n_controls=nu, steps=T, extra_start=lambda _u: np.zeros(0), estimate=estimate,
                           scale=scales)
    return prog
