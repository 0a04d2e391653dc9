"""The shared CasADi step of both transcriptions: m(k+1) = S_k A(u_k, p_k) m(k), built from
the compiled sparse data (the transition's shared polynomials, riskplan.compile.groups),
and the sparse helpers around it."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import casadi as ca
import numpy as np

from riskplan.compile.model import CompiledSystem
from riskplan.spec.expressions import evaluate


def ccs_sparsity(rows: np.ndarray, cols: np.ndarray, shape: tuple[int, int]) -> ca.Sparsity:
    """Sparsity of distinct (row, col) pairs given in column-major order."""
    colind = np.searchsorted(np.asarray(cols), np.arange(shape[1] + 1))
    return ca.Sparsity(shape[0], shape[1], colind.tolist(), np.asarray(rows).tolist())


def sparse_dm(rows: np.ndarray, cols: np.ndarray, values: np.ndarray, shape: tuple[int, int]) -> ca.DM:
    """A CasADi sparse matrix from triplets (duplicates are summed)."""
    nrow, ncol = shape
    key = np.asarray(cols, dtype=np.int64) * nrow + np.asarray(rows, dtype=np.int64)
    unique, inverse = np.unique(key, return_inverse=True)
    data = np.bincount(inverse.ravel(), weights=values, minlength=len(unique))
    c, r = np.divmod(unique, nrow)
    return ca.DM(ccs_sparsity(r, c, shape), data)


class StepFunctions:
    """The CasADi functions of one compiled system, built once and shared."""

    def __init__(self, system: CompiledSystem):
        self.system = system
        #: functions derived from these on first use (riskplan.nlp.hessian's step blocks)
        self.derived: dict[Any, Any] = {}
        n, nu = system.size, len(system.controls)
        n_inputs = len(system.known_inputs)
        m = ca.SX.sym("m", n)
        u = ca.SX.sym("u", nu)
        t = ca.SX.sym("p", n_inputs)  # t_k and the reference's numbers at step k
        env = {c["name"]: u[i] for i, c in enumerate(system.controls)}
        env.update({name: t[i] for i, name in enumerate(system.known_inputs)})
        atoms = [evaluate(a, env, ca.sin, ca.cos) for a in system.atoms]
        feats = monomials(atoms, system.features, ca.SX(1))
        F = ca.vertcat(*feats) if feats else ca.SX(1, 1)
        nf = len(feats)
        groups = system.shared()
        G = groups.count
        # m_next = sum_g P_g(u, t) * (S_g @ m) with P = C @ F(u, t): the only nonlinear part
        # is the small function F of the controls (the features); the rest are two numeric
        # sparse products, so derivatives are cheap to build and to evaluate
        self.features = ca.Function("features", [u, t], [F], ["u", "t"], ["F"])
        C = sparse_dm(groups.poly_rows, groups.poly_feats, groups.poly_coefs, (G, nf))
        # Y(m)[i, g] = sum of entry_scale * m[col] over the entries of row i in polynomial g,
        # as one sparse product onto Y's non-zeros (the same product onto all G * n rows,
        # reshaped, cost 3x as much at 861 moments: the product clears a vector of its rows)
        key = groups.entry_group * n + groups.entry_rows
        nonzeros, which = np.unique(key, return_inverse=True)
        into_y = sparse_dm(which.ravel(), groups.entry_cols, groups.entry_scale, (len(nonzeros), n))
        y_group, y_row = np.divmod(nonzeros, n)   # sorted by (g, i): column-major in (n, G)
        mx_m = ca.MX.sym("m", n)
        mx_u = ca.MX.sym("u", nu)
        mx_t = ca.MX.sym("p", n_inputs)
        Y = ca.MX(ccs_sparsity(y_row, y_group, (n, G)), ca.mtimes(into_y, mx_m))
        m_next = ca.mtimes(Y, ca.mtimes(C, self.features(mx_u, mx_t)))
        self.step = ca.Function("step", [mx_m, mx_u, mx_t], [m_next], ["m", "u", "t"], ["m_next"])
        # d m_next/d m = A(u, t), whose non-zeros are entry_scale * P[entry_group], and
        # d m_next/d u = Y(m) @ C @ dF/du: explicit, for both transcriptions' Jacobians
        dF = ca.Function("features_jacobian", [u, t], [ca.jacobian(F, u)])
        P = ca.mtimes(C, self.features(mx_u, mx_t))
        A = ca.MX(ccs_sparsity(groups.entry_rows, groups.entry_cols, (n, n)),
                  ca.DM(groups.entry_scale) * P[groups.entry_group.tolist()])
        B = ca.mtimes(Y, ca.mtimes(C, dF(mx_u, mx_t)))
        self.sensitivity = ca.Function("sensitivity", [mx_m, mx_u, mx_t], [A, B])
        #: the pieces of the step, m_next = Y(m) C F(u, t), for derivatives built by hand
        self.groups, self.poly = groups, C
        sc = system.stage_cost
        if len(sc["coefs"]):
            C = sparse_dm(sc["feats"], sc["cols"], sc["coefs"], (nf, n))
            stage = ca.dot(F, ca.mtimes(C, m))
        else:
            stage = ca.SX(0)
        self.stage = ca.Function("stage", [m, u, t], [stage])


def monomials(atoms: list[Any], exponents: list[tuple[int, ...]], one: Any) -> list[Any]:
    """The products prod_i atoms[i]**e_i for each exponent tuple e, each made from a shorter
    one times one atom, and every product made once: aerial's 1,055 features of 11 atoms (up
    to degree 24) take 2,613 SX operations instead of 9,664, and the Hessian of a weighted sum
    of them in the controls 32,753 instead of 113,200."""
    made: dict[tuple[int, ...], Any] = {tuple(0 for _ in atoms): one}

    def product(e: tuple[int, ...]) -> Any:
        stack = [e]
        while stack:   # iteratively: a degree-24 chain would recurse 24 deep per feature
            top = stack[-1]
            i = max(j for j, x in enumerate(top) if x)
            shorter = top[:i] + (top[i] - 1,) + top[i + 1:]
            if shorter in made:
                made[top] = made[shorter] * atoms[i]
                stack.pop()
            else:
                stack.append(shorter)
        return made[e]

    return [made[e] if e in made else product(e) for e in map(tuple, exponents)]


def about_the_start(system: CompiledSystem) -> CompiledSystem:
    """``system`` centred on its start at every step (r_k = r_0). Multiple shooting's
    variables are moments: about the start their magnitudes change smoothly along the
    path, as raw moments near the origin do, and IPOPT converges as it did on those
    (measured: underwater T = 20 in 23 iterations against 117 about the twin, the ground
    vehicle in 10 against 38 or more); far from the origin they stay well conditioned
    while the plan travels a few spreads per step. The returned plan is certified about
    its own twin like any other."""
    from riskplan.compile.centre import bind

    assert system.reference is not None, "the system is bound to a reference when compiled"
    return bind(system, np.repeat(system.reference[:1], system.steps + 1, axis=0))


def shift_matrix(system: CompiledSystem, k: int) -> ca.DM:
    """S_k, the re-centring of step k, as a sparse matrix: its sparsity is made once per
    pattern (every step and re-centred copy shares it), only the values per step."""
    p, shifts = system.shift_pattern, system.shifts
    assert shifts is not None, "a system with shifted states"
    n = system.size
    made = system.functions.get("shift_sparsity")
    if made is None or made[0] is not p["rows"]:
        key = np.asarray(p["cols"], dtype=np.int64) * n + np.asarray(p["rows"], dtype=np.int64)
        unique, inverse = np.unique(key, return_inverse=True)
        c, r = np.divmod(unique, n)
        made = system.functions["shift_sparsity"] = (p["rows"], ccs_sparsity(r, c, (n, n)), inverse.ravel())
    _, sparsity, inverse = made
    # and each step's matrix once per set of shifts (a build asks for each several times: 120
    # matrices of 135,751 non-zeros, 0.8 s, on underwater_feasible at order 8)
    cached: tuple[np.ndarray, dict[int, ca.DM]] | None = system.functions.get("shift_matrices")
    if cached is None or cached[0] is not shifts:
        cached = system.functions["shift_matrices"] = (shifts, {})
    if k not in cached[1]:
        cached[1][k] = ca.DM(sparsity, np.bincount(inverse, weights=shifts[k], minlength=sparsity.nnz()).tolist())
    return cached[1][k]


def shift_at(system: CompiledSystem, k: int, value: Any) -> Any:
    """S_k @ value: moments about r_k moved to r_{k+1} (identity without shifted states)."""
    if system.shifts is None:
        return value
    return ca.mtimes(shift_matrix(system, k), value)


def shift_transpose_at(system: CompiledSystem, k: int, value: Any) -> Any:
    """S_k' @ value: a multiplier on the moments about r_{k+1} carried back to those about r_k."""
    if system.shifts is None:
        return value
    return ca.mtimes(shift_matrix(system, k).T, value)


def step_functions(system: CompiledSystem) -> StepFunctions:
    """Built once per compiled system and shared by its re-centred copies (the reference
    enters the functions as an input)."""
    if "step" not in system.functions:
        system.functions["step"] = StepFunctions(system)
    return system.functions["step"]


def control_bounds(system: CompiledSystem) -> tuple[np.ndarray, np.ndarray]:
    lo = np.array([-np.inf if c["low"] is None else c["low"] for c in system.controls])
    hi = np.array([np.inf if c["high"] is None else c["high"] for c in system.controls])
    return np.tile(lo, system.steps), np.tile(hi, system.steps)


def moment_columns(moments_at: Callable[[int], Any], steps: list[int]) -> Any:
    """The moment vectors of ``steps`` as columns: an MX matrix, or the transcription's own
    columns (``moments_at.columns``) where it evaluates functionals of them more cheaply."""
    own = getattr(moments_at, "columns", None)
    return own(steps) if own is not None else ca.horzcat(*[moments_at(k) for k in steps])


def functionals(M: Any, L: np.ndarray) -> Any:
    """L[r] . m(step r) for every column r of ``M`` (see :func:`moment_columns`), as a row."""
    own = getattr(M, "functionals", None)
    return own(L) if own is not None else ca.sum1(ca.sparsify(ca.DM(L.T)) * M)
