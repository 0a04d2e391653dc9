"""Multiple shooting in central moments: each step's variables are the mean of the shifted
states and the moments about that mean.

Raw moments (about a fixed point) are polynomials of the path's displacement: moving the
mean by a few spreads changes E[d^4] by the fourth power of that, so Newton steps taken in
them are poor far from the start, and the chance rows, which cancel E[q]^2 against E[q^2],
have gradients 10^4-10^5 times their values along the dynamics (measured on
integrator_post). About the step's own mean the moments barely change as the path moves;
the mean enters the step as the reference it already takes, and the binomial shift
S(mu_k - mu_k+1) re-centres the result. The rows and the cost read the moments about the
reference the system was bound to (the guess's twin), shifted by S(mu_k - r_k).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from riskplan.compile.model import CompiledSystem
from riskplan.nlp.shooting import Layout, Transcription, moment_scales
from riskplan.nlp.steps import ccs_sparsity, control_bounds, step_functions


class _Shift:
    """S(delta): moments about a moved to moments about b = a - delta, symbolic in delta."""

    def __init__(self, system: CompiledSystem):
        p = system.shift_pattern
        n, ns = system.size, len(system.shifted)
        order = np.lexsort((p["rows"], p["cols"]))
        self.rows, self.cols = p["rows"][order], p["cols"][order]
        self.coefs, self.exps = p["coefs"][order], p["exps"][order]
        delta = ca.SX.sym("delta", ns)
        values = [float(c) * _power(delta, e) for c, e in zip(self.coefs, self.exps)]
        matrix = ca.SX(ccs_sparsity(self.rows, self.cols, (n, n)), ca.vertcat(*values))
        self.function = ca.Function("shift", [delta], [matrix])

    def numeric(self, delta: np.ndarray, m: np.ndarray) -> np.ndarray:
        values = self.coefs * np.prod(np.asarray(delta)[None, :] ** self.exps, axis=1)
        return np.bincount(self.rows, weights=values * m[self.cols], minlength=len(m))


def _power(delta: Any, exps: np.ndarray) -> Any:
    value = ca.SX(1)
    for j, e in enumerate(exps.tolist()):
        if e:
            value = value * delta[j] ** e
    return value


def _shift_of(system: CompiledSystem) -> _Shift:
    if "central_shift" not in system.functions:
        system.functions["central_shift"] = _Shift(system)
    return system.functions["central_shift"]


class CentralShooting(Transcription):
    """Multiple shooting whose variables are, per step, the mean of the shifted states and
    the moments about it (see the module's docstring)."""

    name = "central"
    quadratic_rows = True

    def _indices(self, system: CompiledSystem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(columns of the shifted states in the augmented variables, basis indices of their
        first moments, the other non-constant basis indices)."""
        columns = np.array([system.aug_vars.index(s) for s in system.shifted], dtype=np.int64)
        first = []
        for c in columns.tolist():
            key = [0] * len(system.aug_vars)
            key[c] = 1
            first.append(system.basis_index[tuple(key)])
        first_arr = np.array(first, dtype=np.int64)
        rest = np.setdiff1d(np.arange(1, system.size), first_arr)
        return columns, first_arr, rest

    def central(self, system: CompiledSystem, controls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Means of the shifted states (T+1, n_shifted) and the moments about them (T+1, n),
        propagated about each step's mean as the NLP does (through moments about a distant
        reference E[d^4] would cancel to sigma^4 and lose its digits)."""
        shift = _shift_of(system)
        _, first, _ = self._indices(system)
        step = step_functions(system).step
        controls = np.asarray(controls, dtype=float).reshape(system.steps, -1)
        T = system.steps
        r0 = _reference(system)[0]
        means, central = np.empty((T + 1, len(first))), np.empty((T + 1, system.size))
        means[0] = r0 + system.m0[first]
        central[0] = shift.numeric(-system.m0[first], system.m0)
        times = system.input_matrix()[0]
        with np.errstate(all="ignore"):
            for k in range(T):
                w = np.array(step(central[k], controls[k], np.concatenate([[times[k]], means[k]]))).ravel()
                means[k + 1] = means[k] + w[first]
                central[k + 1] = shift.numeric(-w[first], w)
                central[k + 1, first] = 0.0
        central[0, first] = 0.0
        return means, central

    def layout(self, system, fns, guess, guess_moments, Uflat, U):
        T = system.steps
        columns, first, rest = self._indices(system)
        ns, nr = len(first), len(rest)
        r = _reference(system)
        means, central = self.central(system, guess)
        scale = moment_scales(system, central)[:, rest]                  # (T+1, n_rest)
        squares = [system.basis_index[_square(system, c)] for c in columns]
        rho = np.sqrt(np.maximum(np.max(central[:, squares], axis=0), 1e-300))
        Y = ca.MX.sym("y", ns * T)                 # mu_k = r_k + rho * y_k
        Z = ca.MX.sym("z", nr * T)                 # moments about mu_k / their scale
        Ym, Zm = ca.reshape(Y, ns, T), ca.reshape(Z, nr, T)
        start = self._scaled(np.zeros((0,)), means[:1], central[:1], r[:1], rho, scale[:1], first, rest)
        y_all = ca.horzcat(ca.DM(start[:ns]), Ym)           # steps 0..T
        z_all = ca.horzcat(ca.DM(start[ns:]), Zm)
        defect, about = _step_maps(system, fns, first, rest, T)
        times = ca.DM(system.input_matrix()[:1, :])
        d = defect(z_all[:, :T], y_all[:, :T], z_all[:, 1:], y_all[:, 1:], U, times, ca.DM(r[:T].T),
                   ca.DM(r[1:].T), ca.DM(scale[:T].T), ca.DM(scale[1:].T), ca.DM(rho))
        moments = about(z_all, y_all, ca.DM(scale.T), ca.DM(rho))
        columns_at = [moments[:, k] for k in range(T + 1)]
        lbu, ubu = control_bounds(system)
        nv = (ns + nr) * T
        x0 = self._scaled(guess, means[1:], central[1:], r[1:], rho, scale[1:], first, rest)
        return Layout(ca.vertcat(Uflat, Y, Z), np.concatenate([lbu, np.full(nv, -np.inf)]),
                      np.concatenate([ubu, np.full(nv, np.inf)]), x0, lambda k: columns_at[k],
                      [ca.reshape(d, -1, 1)], columns_at, np.concatenate([rho, scale[1:].ravel()]))

    @staticmethod
    def _scaled(controls, means, central, r, rho, scale, first, rest) -> np.ndarray:
        """The variables (controls, then y and z of every step) at the given means and moments."""
        y = ((means - r) / rho).ravel()
        z = (central[:, rest] / scale).ravel()
        return np.concatenate([np.asarray(controls, float).ravel(), y, z])

    def start(self, system, program, controls):
        _, first, rest = self._indices(system)
        r = _reference(system)
        rho, scale = program.moment_scale[: len(first)], program.moment_scale[len(first):].reshape(-1, len(rest))
        means, central = self.central(system, controls)
        return self._scaled(controls, means[1:], central[1:], r[1:], rho, scale, first, rest)

    def jacobian(self, system, fns, layout, U, risk_rows_of, has_rows, extra=None):
        rows = risk_rows_of(layout.moments_at) if has_rows else []
        g = ca.vertcat(*(layout.g_dyn + rows))
        return ca.jacobian(g, layout.x)

    def ipopt_options(self):
        return {"ipopt.mu_strategy": "adaptive", "ipopt.mumps_pivot_order": 0}


def _step_maps(system: CompiledSystem, fns: Any, first: np.ndarray, rest: np.ndarray, T: int) -> tuple[Any, Any]:
    """The defect of one step and the moments about the reference at one step, as SX
    functions mapped over the horizon (CasADi's derivatives of them are then cheap)."""
    n, ns, nr, nu = system.size, len(first), len(rest), len(system.controls)
    shift = _shift_of(system).function
    step = fns.derived.get("expanded_step")
    if step is None:
        step = fns.derived["expanded_step"] = fns.step.expand()
    z, y, z1, y1 = ca.SX.sym("z", nr), ca.SX.sym("y", ns), ca.SX.sym("z1", nr), ca.SX.sym("y1", ns)
    u, t = ca.SX.sym("u", nu), ca.SX.sym("t", 1)
    r, r1, s, s1, rho = (ca.SX.sym(name, size) for name, size in
                         (("r", ns), ("r1", ns), ("s", nr), ("s1", nr), ("rho", ns)))
    mu, mu1 = r + rho * y, r1 + rho * y1
    full = ca.SX(n, 1)
    full[0] = 1
    full[rest.tolist()] = s * z
    w = ca.mtimes(shift(mu - mu1), step(full, u, ca.vertcat(t, mu)))
    defect = ca.vertcat(w[first.tolist()] / rho, w[rest.tolist()] / s1 - z1)
    d = ca.Function("central_defect", [z, y, z1, y1, u, t, r, r1, s, s1, rho], [defect])
    about = ca.Function("central_about", [z, y, s, rho], [ca.mtimes(shift(rho * y), full)])
    return d.map(T), about.map(T + 1)


def _reference(system: CompiledSystem) -> np.ndarray:
    """The reference the system is bound to, in its shifted states: (T+1, n_shifted)."""
    assert system.reference is not None, "the system is bound to a reference when compiled"
    return system.reference[:, [system.states.index(s) for s in system.shifted]]


def _square(system: CompiledSystem, column: int) -> tuple[int, ...]:
    key = [0] * len(system.aug_vars)
    key[column] = 2
    return tuple(key)


#: variables a transcription can fall back to (see Transcription.fallback): name -> layout
VARIABLES: dict[str, Transcription] = {"central": CentralShooting()}
