"""Single shooting in the means, where the controls move nothing else.

Where the controls move only the means of the states (:mod:`riskplan.compile.spread`:
x(k+1) = A_k x(k) + b_k(u_k) + c_k(w_k)), the moments about each step's mean, C_k, are the
same for every control sequence. They are computed once, at the guess, by propagating about
each step's mean (as :class:`riskplan.nlp.central.CentralShooting` does), and the moments
about the reference the rows read are their binomial shift by the mean's offset,

    m(k) = S(mu_k - r_k) C_k,     mu_(k+1) = mu_k + E[b_k(u_k) + c_k(w_k) + (A_k - I) mu_k],

the second a small map of the controls (the compiled step's first-moment rows about mu_k).
Single shooting's moments otherwise nest T deep in the full moment vector, and so do their
derivatives: here each chance row is a polynomial of a few means per step, and CasADi's own
derivatives of the expanded graph are cheap. The NLP is single shooting's (the same
variables, rows and cost of the same moments, to rounding); IPOPT runs as there, L-BFGS
first, except that it continues with exact Hessians at any horizon. On the files measured
the plans are single shooting's (corridor_far at order 4: 6.22834766 both ways).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from riskplan.compile.model import MOMENT_BUDGET, CompiledSystem
from riskplan.nlp.central import CentralShooting, _power_of, shift_of
from riskplan.nlp.shooting import Layout, SingleShooting, Transcription
from riskplan.nlp.steps import control_bounds, sparse_dm, step_functions


class MeanShooting(SingleShooting):
    """Single shooting whose moments are the shift of fixed central moments by the means."""

    #: CasADi's derivatives of the graph expanded to scalar operations: each step's moments
    #: are a polynomial of a few means, so the expanded graph is small and its exact Hessian
    #: cheap (corridor-like double integrator at order 4, 415 moments: 1.5 ms per Hessian)
    own_jacobian = False

    @staticmethod
    def applies(system: CompiledSystem) -> bool:
        """Where the controls move only the means and the basis is larger than the general
        moment budget: below it single shooting's own derivatives are as fast or faster
        (whole solves, warm, one process: order-8 discs in the plane, 145 moments, 2.5 s
        against 4.3 s here, most of it building the expanded graph's exact Hessian; a
        double integrator in the plane at order 4, 415 moments: 54.6 s against 3.8 s)."""
        return system.in_means and system.size > MOMENT_BUDGET

    def layout(self, system, fns, guess, guess_moments, Uflat, U):
        T = system.steps
        fixed = _Fixed(system, fns, guess)
        mu: Any = ca.DM(fixed.means[0])
        monomials = [None]
        for k in range(T):
            mu = mu + fixed.moves(U[:, k], ca.vertcat(fixed.times[k], mu))
            monomials.append(fixed.shift.monomials(mu - ca.DM(fixed.reference[k + 1])))
        at = fixed.moments(monomials)
        lbu, ubu = control_bounds(system)
        return Layout(Uflat, lbu, ubu, guess.ravel(), at, [], [at(k) for k in range(T + 1)])

    def ipopt_options(self) -> dict[str, Any]:
        return {"expand": True}

    def continues_with_exact_hessian(self, steps: int) -> bool:
        """At any horizon: the expanded graph's exact Hessian does not nest T deep (a double
        integrator at T = 60 ran L-BFGS for 1000 iterations without it)."""
        return True


class MeanMultipleShooting(Transcription):
    """Multiple shooting in the means, where the controls move nothing else: the variables
    are the controls and each step's mean, mu_k = r_k + rho * y_k (rho: see
    ``_Fixed.spread``), tied by the means' step, whose defects are linear in them; each
    chance row is a polynomial of its own step's mean. Multiple shooting of the moments
    carries every moment of every step as a variable instead (a double integrator in the
    plane at order 4: 415 per step) and diverged on a point in 3D (a constraint violation of
    2.6e9 after 150 restoration iterations). Here every iterate's moments are those of a
    distribution (the fixed moments about the mean, shifted), so the chance rows are single
    shooting's, not the quadratic pair."""

    name = "multiple"
    own_jacobian = False
    #: L-BFGS first, then exact Hessians (as in single shooting): with exact Hessians from the
    #: start four of point3d_ball's five starts failed (the first step ran to a constraint
    #: violation of 5e3 under heavy regularization); this way every start converges
    hessian = "limited-memory"

    def continues_with_exact_hessian(self, steps: int) -> bool:
        return True

    @staticmethod
    def applies(system: CompiledSystem) -> bool:
        return system.in_means

    def layout(self, system, fns, guess, guess_moments, Uflat, U):
        T, d = system.steps, len(system.states)
        fixed = _Fixed(system, fns, guess)
        rho = fixed.spread()
        Y = ca.MX.sym("y", d * T)
        Ym = ca.reshape(Y, d, T)
        mu = [ca.DM(fixed.means[0])] + [ca.DM(fixed.reference[k]) + ca.DM(rho) * Ym[:, k - 1]
                                         for k in range(1, T + 1)]
        defects = [(mu[k] + fixed.moves(U[:, k], ca.vertcat(fixed.times[k], mu[k])) - mu[k + 1]) / ca.DM(rho)
                   for k in range(T)]
        at = fixed.moments([None] + [fixed.shift.monomials(ca.DM(rho) * Ym[:, k - 1]) for k in range(1, T + 1)])
        lbu, ubu = control_bounds(system)
        return Layout(ca.vertcat(Uflat, Y), np.concatenate([lbu, np.full(d * T, -np.inf)]),
                      np.concatenate([ubu, np.full(d * T, np.inf)]),
                      np.concatenate([guess.ravel(), ((fixed.means[1:] - fixed.reference[1:]) / rho).ravel()]),
                      at, [ca.vertcat(*defects)], [at(k) for k in range(T + 1)], rho)

    def start(self, system, program, controls):
        means = _means_along(system, step_functions(system), controls)
        reference = _reference_of(system)
        return np.concatenate([np.asarray(controls, float).ravel(),
                               ((means[1:] - reference[1:]) / program.moment_scale).ravel()])

    def ipopt_options(self) -> dict[str, Any]:
        """IPOPT's default (monotone) barrier: multiple shooting's adaptive one cost more
        here (seven files, whole processes: 20.9 s against 17.2 s in all)."""
        return {"expand": True}


class _Fixed:
    """What both transcriptions in the means share: the moments about the mean along the
    guess, the means' step, the binomial shift and the reference the rows read."""

    def __init__(self, system: CompiledSystem, fns: Any, guess: np.ndarray):
        self.system = system
        self.means, self.central = CentralShooting().central(system, guess)
        self.moves, self.shift = _mean_step(system, fns), _MonomialShift(system)
        self.reference, self.times = _reference_of(system), system.input_matrix()[0]

    def moments(self, monomials: list[Any]) -> _MeanMoments:
        return _MeanMoments(self.system.m0, self.shift, self.central, monomials)

    def spread(self) -> np.ndarray:
        """Per state, the unit its mean is measured in: the file's own (as the controls are),
        or the state's largest standard deviation over the horizon where that is larger.
        Measured in units of the standard deviation alone, the L-BFGS phase's first steps
        ran far off (integrator_gap from its deterministic twin's plan: 1000 iterations, a
        constraint violation of 850 at the fifth; in metres: 39 iterations)."""
        system = self.system
        out = np.ones(len(system.states))
        for i, s in enumerate(system.states):
            j = system.basis_index.get(_power_of(system, system.aug_vars.index(s), 2))
            variance = float(np.max(self.central[:, j])) if j is not None else 0.0
            if np.isfinite(variance) and variance > 1.0:
                out[i] = np.sqrt(variance)
        return out


def _reference_of(system: CompiledSystem) -> np.ndarray:
    return system.reference if system.reference is not None else np.zeros((system.steps + 1, len(system.states)))


def _means_along(system: CompiledSystem, fns: Any, controls: np.ndarray) -> np.ndarray:
    """The means (T+1, states) under a control sequence, by the means' step."""
    controls = np.asarray(controls, dtype=float).reshape(system.steps, -1)
    moves, times = _mean_step(system, fns), system.input_matrix()[0]
    means = np.empty((system.steps + 1, len(system.states)))
    means[0] = _reference_of(system)[0] + system.m0[_first_moments(system)]
    for k in range(system.steps):
        means[k + 1] = means[k] + np.asarray(moves(controls[k], np.concatenate([[times[k]], means[k]]))).ravel()
    return means


def _mean_step(system: CompiledSystem, fns: Any) -> ca.Function:
    """(u_k, p_k) -> mu_(k+1) - mu_k with p_k = (t_k, mu_k): the compiled step's first-moment
    rows about the mean mu_k, where the first moments are 0 and only the constant column
    contributes (the dynamics are affine in the states)."""
    if "mean_step" not in system.functions:
        system.functions["mean_step"] = _built_mean_step(system, fns)
    return system.functions["mean_step"]


def _first_moments(system: CompiledSystem) -> list[int]:
    """The basis indices of the states' first moments."""
    return [system.basis_index[_power_of(system, system.aug_vars.index(s), 1)] for s in system.shifted]


def _built_mean_step(system: CompiledSystem, fns: Any) -> ca.Function:
    first = _first_moments(system)
    constant = system.basis_index[(0,) * len(system.aug_vars)]
    groups = system.shared()
    rows = np.isin(groups.entry_rows, first)
    assert np.all(np.isin(groups.entry_cols[rows], first + [constant])), "the dynamics are affine in the states"
    u = ca.SX.sym("u", len(system.controls))
    p = ca.SX.sym("p", len(system.known_inputs))
    F = fns.features(u, p)
    out = [ca.SX(0)] * len(first)
    where = {row: i for i, row in enumerate(first)}
    ends = np.r_[groups.poly_starts[1:], len(groups.poly_coefs)]
    for e in np.flatnonzero(rows & (groups.entry_cols == constant)).tolist():
        g = int(groups.entry_group[e])
        terms = range(int(groups.poly_starts[g]), int(ends[g]))
        value = sum((float(groups.poly_coefs[t]) * F[int(groups.poly_feats[t])] for t in terms), ca.SX(0))
        i = where[int(groups.entry_rows[e])]
        out[i] = out[i] + float(groups.entry_scale[e]) * value
    return ca.Function("mean_step", [u, p], [ca.vertcat(*out)])


class _MonomialShift:
    """S(delta) C = Chat(C) phi(delta): the distinct monomials phi of delta that the binomial
    shift takes (:class:`riskplan.nlp.central.Shift`'s), times a numeric matrix made of C, so
    that the expanded graph has one product per non-zero of Chat (a degree-8 basis in four
    states: 495 monomials)."""

    def __init__(self, system: CompiledSystem):
        shift = shift_of(system)
        self.n, self.count, self.monomials = system.size, shift.count, shift.monomials
        self.rows, self.cols, self.coefs, self.which = shift.rows, shift.cols, shift.coefs, shift.which

    def matrix(self, central: np.ndarray) -> ca.DM:
        values = self.coefs * central[self.cols]
        keep = values != 0
        return sparse_dm(self.rows[keep], self.which[keep], values[keep], (self.n, self.count))

    def weights(self, functional: np.ndarray, central: np.ndarray) -> np.ndarray:
        """functional . Chat(C): the functional of the moments as coefficients of phi."""
        return np.bincount(self.which, weights=functional[self.rows] * self.coefs * central[self.cols],
                           minlength=self.count)


class _MeanMoments:
    """m(k) = Chat(C_k) phi(mu_k - r_k) for k = 0..T, and for the chance rows the columns of
    several steps, whose functionals L . m(k) are taken as (L . Chat(C_k)) . phi: a few
    dozen products each, where L . (Chat phi) would expand to one per non-zero of Chat."""

    def __init__(self, m0: np.ndarray, shift: _MonomialShift, central: np.ndarray, monomials: list[Any]):
        self.m0, self.shift, self.central, self.monomials = m0, shift, central, monomials

    def __call__(self, k: int) -> Any:
        if k == 0:
            return ca.DM(self.m0)
        return ca.mtimes(self.shift.matrix(self.central[k]), self.monomials[k])

    def columns(self, steps: list[int]) -> _MeanColumns:
        return _MeanColumns(self, steps)


class _MeanColumns:
    def __init__(self, moments: _MeanMoments, steps: list[int]):
        self.moments, self.steps = moments, steps

    def functionals(self, L: np.ndarray) -> Any:
        at = self.moments
        out = []
        for r, k in enumerate(self.steps):
            if k == 0:
                out.append(ca.DM(float(L[r] @ at.m0)))
                continue
            w = at.shift.weights(np.asarray(L[r], dtype=float), at.central[k])
            out.append(ca.dot(ca.sparsify(ca.DM(w)), at.monomials[k]))
        return ca.horzcat(*out)
