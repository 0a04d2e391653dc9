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

An angle state's sin and cos are carried in a frame at the angle's mean phi_k, as the
versine and sine of theta - phi_k (riskplan.nlp.rotation): the step maps them to raw
moments, applies the compiled step, and rotates the result into the next step's frame.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from riskplan.compile.model import CompiledSystem
from riskplan.nlp.rotation import angle_columns, rotation_of
from riskplan.nlp.shooting import Layout, Transcription, moment_scales
from riskplan.nlp.steps import ccs_sparsity, control_bounds, step_functions


class Shift:
    """S(delta): moments about a moved to moments about b = a - delta, symbolic in delta."""

    def __init__(self, system: CompiledSystem):
        p = system.shift_pattern
        n, ns = system.size, len(system.shifted)
        order = np.lexsort((p["rows"], p["cols"]))
        self.rows, self.cols = p["rows"][order], p["cols"][order]
        self.coefs, self.exps = p["coefs"][order], p["exps"][order]
        delta = ca.SX.sym("delta", ns)
        # each distinct monomial of delta once (a shift of degree-16 moments in two states:
        # 153 monomials for 4,365 entries)
        unique, inverse = np.unique(self.exps.reshape(len(self.coefs), ns), axis=0, return_inverse=True)
        self.which, self.count = inverse.ravel(), len(unique)   # each entry's monomial, and how many
        monomials = ca.vertcat(*[power_of_delta(delta, e) for e in unique]) if len(unique) else ca.SX(0, 1)
        self.monomials = ca.Function("monomials", [delta], [monomials])
        values = ca.DM(self.coefs) * monomials[self.which.tolist()]
        matrix = ca.SX(ccs_sparsity(self.rows, self.cols, (n, n)), values)
        self.function = ca.Function("shift", [delta], [matrix])

    def numeric(self, delta: np.ndarray, m: np.ndarray) -> np.ndarray:
        values = self.coefs * np.prod(np.asarray(delta)[None, :] ** self.exps, axis=1)
        return np.bincount(self.rows, weights=values * m[self.cols], minlength=len(m))


def power_of_delta(delta: Any, exps: np.ndarray) -> Any:
    value = ca.SX(1)
    for j, e in enumerate(exps.tolist()):
        if e:
            value = value * delta[j] ** e
    return value


def shift_of(system: CompiledSystem) -> Shift:
    if "central_shift" not in system.functions:
        system.functions["central_shift"] = Shift(system)
    return system.functions["central_shift"]


class CentralShooting(Transcription):
    """Multiple shooting whose variables are, per step, the mean of the shifted states and
    the moments about it (see the module's docstring); an angle state's mean is the angle of
    a frame its sin and cos are taken in (riskplan.nlp.rotation)."""

    name = "central"
    row_form = "smooth"

    def _indices(self, system: CompiledSystem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(columns of the shifted states, then the angle states, in the augmented variables;
        basis indices of their first moments; the other non-constant basis indices)."""
        angles = [c[0] for c in angle_columns(system)]
        columns = np.array([system.aug_vars.index(s) for s in system.shifted] + angles, dtype=np.int64)
        first = []
        for c in columns.tolist():
            first.append(system.basis_index[_power_of(system, c, 1)])
        first_arr = np.array(first, dtype=np.int64)
        rest = np.setdiff1d(np.arange(1, system.size), first_arr)
        return columns, first_arr, rest

    def central(self, system: CompiledSystem, controls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Means of the shifted and angle states (T+1, n_means) and the moments about them
        (T+1, n), propagated about each step's mean as the NLP does (through moments about a
        distant reference E[d^4] would cancel to sigma^4 and lose its digits)."""
        shift, rotation = shift_of(system), rotation_of(system)
        _, first, _ = self._indices(system)
        ns = len(system.shifted)
        step = step_functions(system).step
        controls = np.asarray(controls, dtype=float).reshape(system.steps, -1)
        T = system.steps
        r0 = _reference(system)[0]
        means, central = np.empty((T + 1, len(first))), np.empty((T + 1, system.size))

        def into_frame(m: np.ndarray, k: int) -> np.ndarray:
            about = shift.numeric(-m[first[:ns]], m)
            return rotation.numeric(True, means[k, ns:], about) if rotation is not None else about

        means[0] = np.concatenate([r0 + system.m0[first[:ns]], system.m0[first[ns:]]])
        central[0] = into_frame(system.m0, 0)
        times = system.input_matrix()[0]
        with np.errstate(all="ignore"):
            for k in range(T):
                central[k, first] = 0.0
                raw = rotation.numeric(False, means[k, ns:], central[k]) if rotation is not None else central[k]
                w = np.array(step(raw, controls[k], np.concatenate([[times[k]], means[k, :ns]]))).ravel()
                means[k + 1] = np.concatenate([means[k, :ns] + w[first[:ns]], w[first[ns:]]])
                central[k + 1] = into_frame(w, k + 1)
        central[T, first] = 0.0
        return means, central

    def layout(self, system, fns, guess, guess_moments, Uflat, U):
        T, ns = system.steps, len(system.shifted)
        columns, first, rest = self._indices(system)
        nm, nr = len(first), len(rest)
        means, central = self.central(system, guess)
        r = np.hstack([_reference(system), means[:, ns:]])   # the angles' reference: the guess's means
        scale = np.maximum(moment_scales(system, central, _sine_sizes(system, central)),
                           _rounding(system, columns, means, central)[None, :])[:, rest]
        squares = [system.basis_index.get(_power_of(system, c, 2)) for c in columns]
        rho = np.array([np.sqrt(max(np.max(central[:, j]), 1e-300)) if j is not None else 1.0 for j in squares])
        Y = ca.MX.sym("y", nm * T)                 # mu_k = r_k + rho * y_k
        Z = ca.MX.sym("z", nr * T)                 # moments about mu_k / their scale
        Ym, Zm = ca.reshape(Y, nm, T), ca.reshape(Z, nr, T)
        start = self._scaled(np.zeros((0,)), means[:1], central[:1], r[:1], rho, scale[:1], first, rest)
        y_all = ca.horzcat(ca.DM(start[:nm]), Ym)           # steps 0..T
        z_all = ca.horzcat(ca.DM(start[nm:]), Zm)
        defect, about = _step_maps(system, fns, first, rest, T)
        times = ca.DM(system.input_matrix()[:1, :])
        d = defect(z_all[:, :T], y_all[:, :T], z_all[:, 1:], y_all[:, 1:], U, times, ca.DM(r[:T].T),
                   ca.DM(r[1:].T), ca.DM(scale[:T].T), ca.DM(scale[1:].T), ca.DM(rho))
        moments = about(z_all, y_all, ca.DM(scale.T), ca.DM(rho), ca.DM(r[:, ns:].T))
        columns_at = [moments[:, k] for k in range(T + 1)]
        lbu, ubu = control_bounds(system)
        nv = (nm + nr) * T
        x0 = self._scaled(guess, means[1:], central[1:], r[1:], rho, scale[1:], first, rest)
        packed = np.concatenate([rho, r[:, ns:].ravel(), scale[1:].ravel()])
        return Layout(ca.vertcat(Uflat, Y, Z), np.concatenate([lbu, np.full(nv, -np.inf)]),
                      np.concatenate([ubu, np.full(nv, np.inf)]), x0, lambda k: columns_at[k],
                      [ca.reshape(d, -1, 1)], columns_at, packed)

    @staticmethod
    def _scaled(controls, means, central, r, rho, scale, first, rest) -> np.ndarray:
        """The variables (controls, then y and z of every step) at the given means and moments."""
        y = ((means - r) / rho).ravel()
        z = (central[:, rest] / scale).ravel()
        return np.concatenate([np.asarray(controls, float).ravel(), y, z])

    def start(self, system, program, controls):
        _, first, rest = self._indices(system)
        T, ns, nm = system.steps, len(system.shifted), len(first)
        packed = program.moment_scale     # rho, the angles' reference (T+1 steps), the moments' scales
        na = nm - ns
        rho, angles = packed[:nm], packed[nm:nm + (T + 1) * na].reshape(T + 1, na)
        scale = packed[nm + (T + 1) * na:].reshape(-1, len(rest))
        r = np.hstack([_reference(system), angles])
        means, central = self.central(system, controls)
        return self._scaled(controls, means[1:], central[1:], r[1:], rho, scale, first, rest)

    def jacobian(self, system, fns, layout, U, risk_rows_of, has_rows, extra=None):
        rows = risk_rows_of(layout.moments_at) if has_rows else []
        g = ca.vertcat(*(layout.g_dyn + rows))
        return ca.jacobian(g, layout.x)

    def ipopt_options(self):
        return {"ipopt.mu_strategy": "adaptive", "ipopt.mumps_pivot_order": 0}


#: a moment in an angle's frame is measured in units of at least this many times the size
#: of the raw moments it is reached from (see ``_rounding``), so that their rounding (1e-16
#: of them) stays far below IPOPT's constraint tolerance. Measured on unicycle_ellipse from
#: single shooting's optimum (with the floor then taken along the plan): 1e-10 stalled at
#: defects of 1e-6 (71 iterations, acceptable level), 1e-8 at 4e-8 (24), 1e-6 converged in 10
ROUNDING = 1e-6


def _rounding(system: CompiledSystem, columns: np.ndarray, means: np.ndarray, central: np.ndarray) -> np.ndarray:
    """Per moment, ROUNDING times the size of the raw moments the NLP reaches it from where
    it involves an angle (0 elsewhere): the frame's moments are differences of raw ones of
    size 1 in sin and cos (riskplan.nlp.rotation), of the mean angle in the angle, and of
    the spread plus a step's travel in a shifted state (the step's result is about the
    previous mean). Taken over the whole horizon, not per step: along a straight guess the
    raw moments that mix y with the heading vanish by symmetry, and at the controls IPOPT
    tries they do not (2^n for the terms of a power n of sin and cos). ``columns`` are the
    means' augmented columns (see ``CentralShooting._indices``)."""
    if rotation_of(system) is None:
        return np.zeros(system.size)
    basis = np.array(system.basis, dtype=np.int64).reshape(system.size, len(system.aug_vars))
    ns = len(system.shifted)
    sizes = np.ones(len(system.aug_vars))
    for j, c in enumerate(columns.tolist()):
        i = system.basis_index.get(_power_of(system, c, 2))
        spread = float(np.sqrt(max(np.max(central[:, i]), 0.0))) if i is not None else 0.0
        travel = np.max(np.abs(np.diff(means[:, j]))) if j < ns else np.max(np.abs(means[:, j]))
        sizes[c] = max(spread + travel, 1e-300)
    trig = sum(basis[:, c] + basis[:, s] for _, c, s in angle_columns(system))
    involved = (trig + sum(basis[:, a] for a, _, _ in angle_columns(system))) > 0
    return np.where(involved, ROUNDING * 2.0**trig * np.exp(basis @ np.log(sizes)), 0.0)


def _sine_sizes(system: CompiledSystem, central: np.ndarray) -> dict[int, float]:
    """The size of each frame's sine sin(theta - phi) along the moments in the frame: its
    square is not carried (s'^2 = 2 v' - v'^2), so its root-mean-square is read from there."""
    sizes = {}
    for _, c, s in angle_columns(system):
        j1, j2 = (system.basis_index.get(_power_of(system, c, e)) for e in (1, 2))
        if j1 is not None and j2 is not None:
            square = float(np.max(2 * central[:, j1] - central[:, j2]))
            if np.isfinite(square) and square > 0:
                sizes[s] = float(np.sqrt(square))
    return sizes


def _step_maps(system: CompiledSystem, fns: Any, first: np.ndarray, rest: np.ndarray, T: int) -> tuple[Any, Any]:
    """The defect of one step and the moments about the reference at one step, as SX
    functions mapped over the horizon (CasADi's derivatives of them are then cheap)."""
    n, nm, nr, nu, ns = system.size, len(first), len(rest), len(system.controls), len(system.shifted)
    shift, rotation = shift_of(system).function, rotation_of(system)
    step = fns.derived.get("expanded_step")
    if step is None:
        step = fns.derived["expanded_step"] = fns.step.expand()
    z, y, z1, y1 = ca.SX.sym("z", nr), ca.SX.sym("y", nm), ca.SX.sym("z1", nr), ca.SX.sym("y1", nm)
    u, t = ca.SX.sym("u", nu), ca.SX.sym("t", 1)
    r, r1, s, s1, rho = (ca.SX.sym(name, size) for name, size in
                         (("r", nm), ("r1", nm), ("s", nr), ("s1", nr), ("rho", nm)))
    ra = ca.SX.sym("ra", nm - ns)
    mu, mu1 = r + rho * y, r1 + rho * y1
    full = ca.SX(n, 1)
    full[0] = 1
    full[rest.tolist()] = s * z
    raw = ca.mtimes(rotation.from_frame(mu[ns:]), full) if rotation is not None else full
    w = ca.mtimes(shift(mu[:ns] - mu1[:ns]), step(raw, u, ca.vertcat(t, mu[:ns])))
    if rotation is not None:
        w = ca.mtimes(rotation.into_frame(mu1[ns:]), w)
    defect = ca.vertcat(w[first.tolist()] / rho, w[rest.tolist()] / s1 - z1)
    d = ca.Function("central_defect", [z, y, z1, y1, u, t, r, r1, s, s1, rho], [defect])
    mu_a = ra + rho[ns:] * y[ns:]
    about_raw = ca.mtimes(rotation.from_frame(mu_a), full) if rotation is not None else full
    about = ca.Function("central_about", [z, y, s, rho, ra], [ca.mtimes(shift(rho[:ns] * y[:ns]), about_raw)])
    return d.map(T), about.map(T + 1)


def _reference(system: CompiledSystem) -> np.ndarray:
    """The reference the system is bound to, in its shifted states: (T+1, n_shifted)."""
    assert system.reference is not None, "the system is bound to a reference when compiled"
    return system.reference[:, [system.states.index(s) for s in system.shifted]]


def _power_of(system: CompiledSystem, column: int, power: int) -> tuple[int, ...]:
    """The exponents of the monomial v^power of the augmented variable in ``column``."""
    key = [0] * len(system.aug_vars)
    key[column] = power
    return tuple(key)


#: variables a transcription can fall back to (see Transcription.fallback): name -> layout
VARIABLES: dict[str, Transcription] = {"central": CentralShooting()}
