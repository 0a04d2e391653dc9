"""Multiple shooting's Hessian of the Lagrangian, with the dynamics' part by hand.

The step map m_{k+1} = step(m_k, u_k) is linear in the moments, so the defects' part of the
Lagrangian, sum_k w_k' step(m_k, u_k), has no moment-moment block: per step only the
control-control block and the control-moment block, computed by one small mapped function
of (m_k, u_k, w_k). CasADi's own Hessian colours the whole mapped graph instead, which at
T = 320 cost 2 s to build and 0.3 s per evaluation (underwater_feasible). The objective and
the chance rows, shallow functions of each step's moments and controls, keep CasADi's AD.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from riskplan.compile.model import CompiledSystem
from riskplan.nlp.steps import StepFunctions, sparse_dm


def _step_blocks(fns: StepFunctions, n: int, nu: int, n_inputs: int) -> ca.Function:
    """(m, u, p, w) -> (d2/du2, d2/du dm) of w' step(m, u, p), dense."""
    m, u, p, w = ca.MX.sym("m", n), ca.MX.sym("u", nu), ca.MX.sym("p", n_inputs), ca.MX.sym("w", n)
    ell = ca.dot(w, fns.step(m, u, p))
    grad_u = ca.gradient(ell, u)
    return ca.Function("step_hessian", [m, u, p, w],
                       [ca.densify(ca.jacobian(grad_u, u)), ca.densify(ca.jacobian(grad_u, m))])


def _adjoint_weights(system: CompiledSystem, lam: Any, scale: np.ndarray) -> Any:
    """w_k = S_k' [0; lam_k / s_k]: the defect multipliers carried back to step k's map."""
    T, n = system.steps, system.size
    lam = ca.reshape(lam, n - 1, T)
    columns = []
    for k in range(T):
        w = ca.vertcat(0, lam[:, k] / ca.DM(scale[k]))
        if system.shifts is not None:
            p = system.shift_pattern
            w = ca.mtimes(sparse_dm(p["rows"], p["cols"], system.shifts[k], (n, n)).T, w)
        columns.append(w)
    return ca.horzcat(*columns)


def _placement(T: int, nu: int, n: int, scale: np.ndarray) -> tuple[ca.Sparsity, np.ndarray, np.ndarray]:
    """The upper triangle's structure of the dynamics' blocks in x = [u_0..u_{T-1}, z_0..z_{T-1}]
    (z_{k-1} holds the moments of step k), which entry of [vec(H_uu); vec(H_um)] each
    non-zero takes, and the factor (the moment's scale) it is multiplied by."""
    rows, cols, source, factor = [], [], [], []
    for k in range(T):
        for j in range(nu):
            for i in range(j + 1):
                rows.append(k * nu + i)
                cols.append(k * nu + j)
                source.append((k * nu + j) * nu + i)
                factor.append(1.0)
        if k == 0:
            continue  # m_0 is fixed
        for j in range(n - 1):
            for i in range(nu):
                rows.append(k * nu + i)
                cols.append(T * nu + (k - 1) * (n - 1) + j)
                source.append(T * nu * nu + (k * n + 1 + j) * nu + i)
                factor.append(float(scale[k - 1][j]))
    order = np.lexsort((np.array(rows), np.array(cols)))
    rows_s, cols_s = np.array(rows)[order], np.array(cols)[order]
    size = T * nu + T * (n - 1)
    colind = np.searchsorted(cols_s, np.arange(size + 1))
    return (ca.Sparsity(size, size, colind.tolist(), rows_s.tolist()), np.array(source)[order],
            np.array(factor)[order])


def multiple_shooting_hessian(system: CompiledSystem, fns: StepFunctions, layout: Any, U: Any, f: Any,
                              rows: Any, n_dyn: int) -> ca.Function:
    """hess_lag(x, p, lam_f, lam_g): the upper triangle of the Hessian of
    lam_f f + lam_g' [defects; rows] for multiple shooting's variables."""
    T, nu, n = system.steps, len(system.controls), system.size
    x, scale = layout.x, layout.moment_scale
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", n_dyn + int(rows.numel()))
    rest = lam_f * f + (ca.dot(lam_g[n_dyn:], rows) if rows.numel() else 0)
    hessian: Any = ca.triu(ca.hessian(rest, x)[0])
    inputs = ca.DM(system.input_matrix())
    blocks = _step_blocks(fns, n, nu, inputs.shape[0]).map(T)
    W = _adjoint_weights(system, lam_g[:n_dyn], scale)
    H_uu, H_um = blocks(ca.horzcat(*layout.moments[:T]), U, inputs, W)
    sparsity, source, factor = _placement(T, nu, n, scale)
    values = ca.vertcat(ca.vec(H_uu), ca.vec(H_um))[source.tolist()] * ca.DM(factor)
    hessian = hessian + ca.MX(sparsity, values)
    return ca.Function("hess_lag", [x, ca.MX.sym("p", 0, 1), lam_f, lam_g], [hessian],
                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
