"""Multiple shooting's Hessian of the Lagrangian, with the dynamics' and the chance rows'
parts assembled by hand.

The step map m_{k+1} = step(m_k, u_k) is linear in the moments, so the defects' part of the
Lagrangian, sum_k w_k' step(m_k, u_k), has no moment-moment block: per step only the
control-control block and the control-moment block, computed by one small mapped function
of (m_k, u_k, w_k). CasADi's own Hessian colours the whole mapped graph instead, which at
T = 320 cost 2 s to build and 0.3 s per evaluation (underwater_feasible). Each chance row
is a function of two linear forms of its step's moments, so its Hessian is a sum of outer
products of their coefficient vectors, weighted by the row's curvature in the two (computed
by CasADi on scalars). The objective keeps CasADi's AD (0.05 s to build at T = 320). At
T = 320 the whole Hessian now takes 0.7 s to build and 0.035 s per evaluation.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from riskplan.compile.model import CompiledSystem
from riskplan.nlp.steps import StepFunctions, ccs_sparsity, shift_transpose_at, sparse_dm


def _step_blocks(fns: StepFunctions, n: int, nu: int, n_inputs: int) -> ca.Function:
    """(m, u, p, w) -> (d2/du2, d2/du dm) of w' step(m, u, p), dense; made once per step
    function. With the step written as Y(m) C F(u, p) (Y linear in m, see
    :class:`riskplan.nlp.steps.StepFunctions`), w' step = a' F(u, p) where a = C' Q(w) m and
    Q(w) = d(Y(m)' w)/dm is sparse and linear in w, so

        d2/du2 = sum_f a_f d2F_f/du2,    d2/du dm = (C dF/du)' Q(w):

    the features' Hessians in SX (a few controls), the rest sparse products. Expanding the
    whole step's Hessian to SX instead took 0.6-0.8 s on underwater_feasible with the
    moments bound."""
    key = ("step_hessian", n, nu, n_inputs)
    if key not in fns.derived:
        groups, C = fns.groups, fns.poly
        u_s, t_s, a_s = ca.SX.sym("u", nu), ca.SX.sym("t", n_inputs), ca.SX.sym("a", C.shape[1])
        F = fns.features(u_s, t_s)
        curvature = ca.Function("feature_curvature", [u_s, t_s, a_s],
                                [ca.hessian(ca.dot(a_s, F), u_s)[0], ca.jacobian(F, u_s)])
        # Q(w)[g, j] = sum of entry_scale * w[row] over the entries (row, j) of group g
        pair = groups.entry_cols * groups.count + groups.entry_group
        unique, which = np.unique(pair, return_inverse=True)
        pattern_cols, pattern_rows = np.divmod(unique, groups.count)
        spread = sparse_dm(which.ravel(), groups.entry_rows, groups.entry_scale, (len(unique), n))
        m, u, p, w = ca.MX.sym("m", n), ca.MX.sym("u", nu), ca.MX.sym("p", n_inputs), ca.MX.sym("w", n)
        Q = ca.MX(ccs_sparsity(pattern_rows, pattern_cols, (groups.count, n)), ca.mtimes(spread, w))
        H_uu, dF = curvature(u, p, ca.mtimes(C.T, ca.mtimes(Q, m)))
        fns.derived[key] = ca.Function("step_hessian", [m, u, p, w], [
            ca.densify(H_uu), ca.densify(ca.mtimes(ca.mtimes(C, dF).T, Q))])
    return fns.derived[key]


def _adjoint_weights(system: CompiledSystem, lam: Any, scale: np.ndarray) -> Any:
    """w_k = S_k' [0; lam_k / s_k]: the defect multipliers carried back to step k's map."""
    T, n = system.steps, system.size
    lam = ca.reshape(lam, n - 1, T)
    columns = []
    for k in range(T):
        columns.append(shift_transpose_at(system, k, ca.vertcat(0, lam[:, k] / ca.DM(scale[k]))))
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


def _row_curvatures(bound: str, n_parts: int, form: str) -> tuple[ca.Function, tuple[bool, bool, bool]]:
    """(mean, second, kappa) -> the second derivatives (d2/dmean2, d2/dmean dsecond,
    d2/dsecond2) of each of the bound's rows, one column per row part; and which of the
    three are not structurally zero for some part (the quadratic rows are curved in the
    mean only: the others then need no entries)."""
    from riskplan import bounds
    from riskplan.nlp.transcription import DELTA, IMPOSSIBLE_MOMENTS

    a, b, kap = ca.SX.sym("a"), ca.SX.sym("b"), ca.SX.sym("kappa")
    parts = bounds.get(bound).rows(a, b, kap, form, DELTA, IMPOSSIBLE_MOMENTS)
    assert len(parts) == n_parts
    columns, needed = [], [False, False, False]
    for part in parts:
        H = ca.hessian(part, ca.vertcat(a, b))[0]
        column = [H[0, 0], H[0, 1], H[1, 1]]
        needed = [was or not entry.is_zero() for was, entry in zip(needed, column)]
        columns.append(ca.vertcat(*column))
    function = ca.Function("row_curvatures", [a, b, kap], [ca.horzcat(*columns)])
    return function, (needed[0], needed[1], needed[2])


def _rows_hessian(system: CompiledSystem, pieces: list[Any], lam: Any, scale: np.ndarray) -> Any:
    """The chance rows' part: each row is a function of its step's scaled mean
    mu_r' m_k and second moment nu_r' m_k, so its Hessian in the moments is
    a mu mu' + b (mu nu' + nu mu') + c nu nu' (a, b, c its curvatures); in z_{k-1},
    m_k[1:] = s_{k-1} z_{k-1}. The products of the coefficient vectors are numbers made
    once; at each evaluation only the curvatures are computed and summed into place."""
    T, nu, n = system.steps, len(system.controls), system.size
    size = T * nu + T * (n - 1)
    curvatures, entries = [], []
    offset, first = 0, 0
    for c, row_scale, kap, mean, second, n_parts, form in pieces:
        R = len(c.steps)
        curvatures_of, needed = _row_curvatures(c.bound, n_parts, form)
        curv = curvatures_of.map(R)(mean.T, second.T, kap)                         # (3, R * parts)
        weights = ca.reshape(lam[offset:offset + R * n_parts], R, n_parts).T      # (parts, R)
        offset += R * n_parts
        curvatures.append(ca.vertcat(*[ca.sum1(ca.reshape(curv[i, :], n_parts, R) * weights) for i in range(3)]))
        entries += _row_entries(c, row_scale, scale, T, nu, n, first, needed)
        first += R
    if not entries:
        return ca.MX(size, size)
    at_row, at_col, r, products = (np.concatenate(part) for part in zip(*entries))
    key = at_col * size + at_row
    unique, inverse = np.unique(key, return_inverse=True)
    summation = sparse_dm(inverse, np.arange(len(key)), np.ones(len(key)), (len(unique), len(key)))
    coef = ca.horzcat(*curvatures)                                                # (3, rows)
    values = sum(ca.DM(products[:, i]) * coef[i, :].T[r.tolist()] for i in range(3))
    cols, rows = np.divmod(unique, size)
    colind = np.searchsorted(cols, np.arange(size + 1))
    return ca.MX(ca.Sparsity(size, size, colind.tolist(), rows.tolist()), ca.mtimes(summation, values))


def _row_entries(c: Any, row_scale: np.ndarray, scale: np.ndarray, T: int, nu: int, n: int, first: int,
                 needed: tuple[bool, bool, bool]) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Per row of constraint ``c``: the upper-triangle positions (in x) its Hessian touches,
    the row's global index, and there mu_i mu_j, mu_i nu_j + nu_i mu_j, nu_i nu_j (over the
    support of mu alone where only the mean's curvature is ``needed``)."""
    out = []
    for r, k in enumerate(c.steps):
        if k == 0:
            continue  # step 0's moments are fixed
        mu = (c.mean[r] / row_scale[r])[1:] * scale[k - 1]
        nv = (c.second[r] / row_scale[r] ** 2)[1:] * scale[k - 1]
        support = np.nonzero((mu != 0) | ((nv != 0) & (needed[1] or needed[2])))[0]
        ii, jj = np.triu_indices(len(support))
        i, j = support[ii], support[jj]
        products = np.column_stack([mu[i] * mu[j], mu[i] * nv[j] + nv[i] * mu[j], nv[i] * nv[j]])
        base = T * nu + (k - 1) * (n - 1)
        out.append((base + i, base + j, np.full(len(i), first + r), products))
    return out


def multiple_shooting_hessian(system: CompiledSystem, fns: StepFunctions, layout: Any, U: Any, f: Any,
                              pieces: list[Any], n_dyn: int, n_g: int) -> ca.Function:
    """hess_lag(x, p, lam_f, lam_g): the upper triangle of the Hessian of
    lam_f f + lam_g' [defects; rows] for multiple shooting's variables; ``pieces`` say what
    the chance rows are made of (see :func:`riskplan.nlp.transcription._risk_terms`)."""
    T, nu, n = system.steps, len(system.controls), system.size
    x, scale = layout.x, layout.moment_scale
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", n_g)
    hessian: Any = ca.triu(ca.hessian(lam_f * f, x)[0]) + _rows_hessian(system, pieces, lam_g[n_dyn:], scale)
    inputs = ca.DM(system.input_matrix())
    blocks = _step_blocks(fns, n, nu, inputs.shape[0]).map(T)
    W = _adjoint_weights(system, lam_g[:n_dyn], scale)
    H_uu, H_um = blocks(ca.horzcat(*layout.moments[:T]), U, inputs, W)
    sparsity, source, factor = _placement(T, nu, n, scale)
    values = ca.vertcat(ca.vec(H_uu), ca.vec(H_um))[source.tolist()] * ca.DM(factor)
    hessian = hessian + ca.MX(sparsity, values)
    return ca.Function("hess_lag", [x, ca.MX.sym("p", 0, 1), lam_f, lam_g], [hessian],
                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])


def single_shooting_builder(system: CompiledSystem, fns: StepFunctions, layout: Any, U: Any, x: Any, extra: Any,
                            objective_of: Any, equalities: list[Any], rows_of: Any, n_g: int) -> Any:
    """What builds :func:`single_shooting_hessian` when it is first needed, for the Lagrangian
    lam_f objective + lam_g' [equalities; chance rows] (``objective_of(at, U)`` and
    ``rows_of(at)`` with the moments of step k given by ``at(k)``; g has ``n_g`` rows)."""
    n_eq = int(sum(e.numel() for e in equalities))

    def lagrangian(at: Any, Um: Any, lam_f: Any, lam_g: Any) -> Any:
        total = lam_f * objective_of(at, Um)
        if n_eq:
            total = total + ca.dot(lam_g[:n_eq], ca.vertcat(*equalities))
        if n_g > n_eq:
            total = total + ca.dot(lam_g[n_eq:], ca.vertcat(*rows_of(at)))
        return total

    return lambda: single_shooting_hessian(system, fns, layout, U, x, extra, lagrangian, n_g)


def single_shooting_hessian(system: CompiledSystem, fns: StepFunctions, layout: Any, U: Any, x: Any, extra: Any,
                            phi_of: Any, n_g: int) -> ca.Function:
    """hess_lag(x, p, lam_f, lam_g) for single shooting, x = [u; e] (controls, then the
    appended variables e = ``extra``, None if there are none), by the second-order adjoint
    of m_{k+1} = R_k step(m_k, u_k) (R_k the shift of the moments' centre, see
    :func:`riskplan.nlp.steps.shift_at`).

    ``phi_of(at, lam_f, lam_g)`` is the Lagrangian with the moments of step k given by
    ``at(k)``. With the moments as symbols M its Hessian in z = (M, u, e) is sparse (a row
    touches its step's moments); with dM/du the forward sensitivities and lambda_k the
    adjoints (lambda_T = dphi/dm_T, lambda_k = dphi/dm_k + A_k' lambda_{k+1}):

        H = P' H_z P + sum_k [d2/du_k2, d2/du_k dm_k dm_k/du] of lambda_{k+1}' R_k step

    with P = [dM/du, 0; I, 0; 0, I] (the step is linear in the moments: no moment-moment
    term). CasADi's own Hessian sweeps the T-deep graph forward over reverse once per
    control and per appended variable coupled to them (every certificate coefficient
    is): underwater_feasible with the moments bound, 164 variables, 0.17-0.24 s per
    evaluation."""
    from riskplan.nlp.shooting import forward_sensitivities

    T, nu, n = system.steps, len(system.controls), system.size
    e = extra if extra is not None else ca.MX(0, 1)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g)
    M = [ca.MX.sym(f"m{k}", n) for k in range(1, T + 1)]
    stacked, Us = ca.vertcat(*M), ca.MX.sym("u", T * nu)
    phi = phi_of(lambda k: M[k - 1] if k else ca.DM(system.m0), ca.reshape(Us, nu, T), lam_f, lam_g)
    z = ca.vertcat(stacked, Us, e)
    H_z, _ = ca.hessian(phi, z)
    lifted = ca.Function("lifted", [stacked, Us, e, lam_f, lam_g], [H_z, ca.gradient(phi, stacked)])
    H_z, grad_m = lifted(ca.vertcat(*layout.moments[1:]), ca.vec(U), e, lam_f, lam_g)
    A, S = forward_sensitivities(system, fns, layout.moments, U)     # S[k] = dm_{k+1}/du
    dM = ca.vertcat(*S)
    # adjoints, and the weights w_k = R_k' lambda_{k+1} on step k's own output
    lam = grad_m[(T - 1) * n:]
    weights: list[Any] = []
    for k in range(T - 1, -1, -1):
        weights.insert(0, shift_transpose_at(system, k, lam))
        if k:
            lam = grad_m[(k - 1) * n:k * n] + ca.mtimes(A[k].T, weights[0])   # (R_k A_k)' lam
    blocks = _step_blocks(fns, n, nu, system.input_matrix().shape[0]).map(T)
    H_uu, H_um = blocks(ca.horzcat(*layout.moments[:T]), U, ca.DM(system.input_matrix()), ca.horzcat(*weights))
    cross = ca.vertcat(ca.MX(nu, T * nu), *[ca.mtimes(H_um[:, k * n:(k + 1) * n], S[k - 1]) for k in range(1, T)])
    dynamics = ca.diagcat(*[H_uu[:, k * nu:(k + 1) * nu] for k in range(T)]) + cross + cross.T
    nM, nU = T * n, T * nu
    H_MM, H_MU, H_ME = H_z[:nM, :nM], H_z[:nM, nM:nM + nU], H_z[:nM, nM + nU:]
    MU = ca.mtimes(dM.T, H_MU)
    H_uu_all = ca.mtimes(ca.mtimes(dM.T, H_MM), dM) + MU + MU.T + H_z[nM:nM + nU, nM:nM + nU] + dynamics
    H_ue = ca.mtimes(dM.T, H_ME) + H_z[nM:nM + nU, nM + nU:]
    hessian = ca.blockcat([[H_uu_all, H_ue], [H_ue.T, H_z[nM + nU:, nM + nU:]]])
    return ca.Function("hess_lag", [x, ca.MX.sym("p", 0, 1), lam_f, lam_g], [ca.triu(hessian)],
                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])

