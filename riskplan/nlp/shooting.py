"""The transcriptions, one class each behind one interface, and their registry.

A transcription owns its variables and their start, how the moments of each step are
reached (``moments_at``), the dynamics rows, the constraint Jacobian and its IPOPT options;
:func:`riskplan.nlp.transcription.build` assembles the rest (risk rows, objective) the same
way for both. Adding one is one class here (or in a module of its own) and one registry entry.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from riskplan.compile.model import CompiledSystem
from riskplan.nlp.rotation import rotation_of
from riskplan.nlp.steps import StepFunctions, about_the_start, control_bounds, shift_at


@dataclass
class Layout:
    """The variables of a transcription and how to read the moments from them."""

    x: Any
    lbx: np.ndarray
    ubx: np.ndarray
    x0: np.ndarray
    moments_at: Callable[[int], Any]
    g_dyn: list[Any] = field(default_factory=list)
    moments: list[Any] = field(default_factory=list)   # m(0..T) as expressions of x
    moment_scale: np.ndarray | None = None


class Transcription:
    name = ""
    #: how each chance constraint is written (riskplan.bounds.base.Bound.rows): the sqrt row
    #: where the moments are always a distribution's, else a form smooth where they are not
    row_form = "sqrt"
    #: IPOPT's Hessian: "limited-memory" (L-BFGS) or "exact"
    hessian = "exact"
    #: the constraint Jacobian is the transcription's (``jacobian``), not CasADi's AD
    own_jacobian = True

    def system_for(self, system: CompiledSystem) -> CompiledSystem:
        return system

    def fallback(self, system: CompiledSystem) -> str | None:
        """Other variables (a name in ``VARIABLES``) to try a start again in when these fail
        to converge from it; None if there are none."""
        return None

    def fallback_first(self, system: CompiledSystem) -> bool:
        """Whether a start tries the fallback variables before these."""
        return False

    def layout(self, system: CompiledSystem, fns: StepFunctions, guess: np.ndarray, guess_moments: np.ndarray,
               Uflat: Any, U: Any) -> Layout:
        raise NotImplementedError

    def start(self, system: CompiledSystem, program: Any, controls: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def jacobian(self, system: CompiledSystem, fns: StepFunctions, layout: Layout, U: Any,
                 risk_rows_of: Callable, has_rows: bool, extra: Any = None) -> Any:
        raise NotImplementedError

    def ipopt_options(self) -> dict[str, Any]:
        return {}

    def continues_with_exact_hessian(self, steps: int) -> bool:
        return False


class SingleShooting(Transcription):
    """The controls are the only variables; the moments are expressions of them."""

    name = "single"
    hessian = "limited-memory"  # exact Hessians of a graph nested T deep cost more to build than they save
    #: L-BFGS continues with exact Hessians up to this many steps (see solve.ipopt; from 40
    #: steps on the solve starts near the plan of a coarse horizon). The Hessian is assembled by
    #: the second-order adjoint (riskplan.nlp.hessian): unicycle_two_posts at T = 24 with it
    #: 3.6 s, with L-BFGS alone 6.7 s, the same plan
    exact_continuation_steps = 32

    def layout(self, system, fns, guess, guess_moments, Uflat, U):
        moments = [ca.DM(system.m0)]
        for k in range(system.steps):
            moments.append(shift_at(system, k, fns.step(moments[-1], U[:, k], system.step_inputs(k))))
        lbu, ubu = control_bounds(system)
        return Layout(Uflat, lbu, ubu, guess.ravel(), lambda k: moments[k], [], moments)

    def start(self, system, program, controls):
        return controls.ravel()

    def jacobian(self, system, fns, layout, U, risk_rows_of, has_rows, extra=None):
        return _single_shooting_jacobian(system, fns, layout.moments, U, risk_rows_of, extra)

    def continues_with_exact_hessian(self, steps: int) -> bool:
        return steps <= self.exact_continuation_steps


def moment_scales(system, moments: np.ndarray, sizes: dict[int, float] | None = None) -> np.ndarray:
    """Per step and moment, the size a moment variable is measured in: its magnitude along
    the guess, but at least its natural size prod_v rho_v^alpha_v, where rho_v is the largest
    root-mean-square of the augmented variable v over the horizon (1 for sin/cos atoms and
    where E[v^2] is not carried). A moment that is 0 at the guess (an odd moment of
    symmetric noise) is then not measured in units of 1e-12, which let IPOPT's first step
    run to 1e12. ``sizes`` gives rho_v where E[v^2] is not carried but known otherwise."""
    basis = np.array(system.basis, dtype=float)           # (n, n_aug)
    rho = np.ones(basis.shape[1])
    index = system.basis_index
    for v in range(basis.shape[1]):
        square = [0] * basis.shape[1]
        square[v] = 2
        j = index.get(tuple(square))
        if j is not None:
            rms = float(np.sqrt(np.max(np.abs(moments[:, j]))))
            rho[v] = rms if np.isfinite(rms) and rms > 0 else 1.0
    for v, size in (sizes or {}).items():
        rho[v] = size
    natural = np.exp(basis @ np.log(rho))                 # (n,)
    return np.maximum(np.abs(moments), natural[None, :])


class MultipleShooting(Transcription):
    """The moments of every step are variables too (about the start, scaled by their
    magnitude along the guess), tied by the step function."""

    name = "multiple"
    row_form = "quadratic"

    def system_for(self, system):
        return about_the_start(system)

    def fallback(self, system):
        """Central moments (riskplan.nlp.central) where every state is shifted or an angle.
        Measured: about the start IPOPT leaves even single shooting's optimum on integrator_post
        (its chance rows' gradients in the moments are 10^4-10^5 times their values along the
        dynamics) and fails from every start; in central moments it converges in 11 iterations.
        They are not the first choice: on underwater_feasible and aerial they converged to
        costlier plans (19.223 and 136.36 against 19.151 and 134.92) in more iterations. Angle
        states' sin and cos are taken in a frame at the angle's mean (riskplan.nlp.rotation),
        where the basis is closed under it: unicycle_offset_post then converges from both
        starts (it failed in 1000 iterations without)."""
        return "central" if system.shifted and (not system.angle_states or rotation_of(system)) else None

    def fallback_first(self, system):
        """Central moments first where a state is an angle: there about the start its sin and
        cos move far from their start as it turns, and the start's share was spent in vain.
        Measured (``--transcription multiple``, whole processes, two jobs): unicycle_ellipse
        26.1 -> 6.2 s (162 -> 12 iterations), unicycle_two_posts 34.9 -> 21.7 s,
        methods/far_post 34.6 -> 19.9 s, unicycle_offset_post 7.6 -> 3.6 s, the same plans.
        Not where no state is an angle: underwater_feasible converges about the start in 27
        iterations (1.7 s) and spent 500 in central moments first (308 s). The planner gives
        the fallback two thirds of a start's iterations when it goes first."""
        return bool(system.angle_states) and self.fallback(system) is not None

    def layout(self, system, fns, guess, guess_moments, Uflat, U):
        T, n = system.steps, system.size
        # constant monomial (index 0) is not a variable
        scale = moment_scales(system, guess_moments)[1:, 1:]  # (T, n-1)
        Z = ca.MX.sym("z", (n - 1) * T)
        Zm = ca.reshape(Z, n - 1, T)
        scaled = [ca.DM(system.m0)] + [ca.vertcat(1, ca.DM(scale[k - 1]) * Zm[:, k - 1]) for k in range(1, T + 1)]
        prev = ca.horzcat(*scaled[:T])
        mapped = fns.step.map(T)(prev, U, ca.DM(system.input_matrix()))
        nxt = ca.horzcat(*[shift_at(system, k, mapped[:, k]) for k in range(T)])
        target = ca.horzcat(*[Zm[:, k] for k in range(T)])
        defect = nxt[1:, :] / ca.DM(scale.T) - target
        lbu, ubu = control_bounds(system)
        return Layout(
            ca.vertcat(Uflat, Z), np.concatenate([lbu, np.full((n - 1) * T, -np.inf)]),
            np.concatenate([ubu, np.full((n - 1) * T, np.inf)]),
            np.concatenate([guess.ravel(), (guess_moments[1:, 1:] / scale).ravel()]),
            lambda k: scaled[k], [ca.reshape(defect, -1, 1)], scaled, scale,
        )

    def start(self, system, program, controls):
        moments = self.system_for(system).propagate(controls)
        return np.concatenate([controls.ravel(), (moments[1:, 1:] / program.moment_scale).ravel()])

    def jacobian(self, system, fns, layout, U, risk_rows_of, has_rows, extra=None):
        return _multiple_shooting_jacobian(system, fns, layout.moments, U, layout.moment_scale, risk_rows_of,
                                           has_rows, extra)

    def ipopt_options(self):
        # measured on the horizon series: the adaptive barrier keeps the iteration count
        # flat in T (underwater T = 40: 24 iterations instead of 100), and the AMD ordering
        # keeps MUMPS's fill-in of the block-banded KKT matrix low (ground vehicle T = 20:
        # 1.2 s instead of 2.9 s)
        return {"ipopt.mu_strategy": "adaptive", "ipopt.mumps_pivot_order": 0}


#: the registry: name -> transcription
TRANSCRIPTIONS: dict[str, Transcription] = {t.name: t for t in (SingleShooting(), MultipleShooting())}


def _single_shooting_jacobian(system: CompiledSystem, fns: StepFunctions, moments: list, U, risk_rows_of,
                              extra: Any = None):
    """The Jacobian of single shooting's chance-constraint rows, by forward sensitivities:
    S(k+1) = [A_k S(k), B_k] with S(k) = d m(k)/d(u_0..u_{k-1}), and each row's derivative
    in the moments of its step times S(k). CasADi's own AD sweeps all T steps for every
    control, at T^2 times the cost of a step; this costs T^2 small products of the moment
    maps (underwater at T = 80: 1.8 s of a 2.2 s IPOPT run went to the Jacobian)."""
    _, blocks = forward_sensitivities(system, fns, moments, U)
    return ca.mtimes(rows_by_moments(system, risk_rows_of, moments, extra), ca.vertcat(*blocks))


def forward_sensitivities(system: CompiledSystem, fns: StepFunctions, moments: list, U) -> tuple[list, list]:
    """Along single shooting's ``moments``: the step maps' A_k, with d m(k+1)/d m(k) =
    R_k A_k (R_k the shift, see :func:`riskplan.nlp.steps.shift_at`), and
    S(k+1) = d m(k+1)/d(u_0..u_{T-1}) = R_k [A_k S(k), B_k, 0]. The shift is applied to the
    product, not to A_k: R_k A_k is a sparse-sparse product (underwater_feasible with the
    moments bound: 10,626 non-zeros each, 0.7 ms per step, more than the rest)."""
    T, nu, n = system.steps, len(system.controls), system.size
    S = ca.MX(n, 0)
    maps, blocks = [], []
    for k in range(T):
        A, B = fns.sensitivity(moments[k], U[:, k], system.step_inputs(k))
        maps.append(A)
        S = shift_at(system, k, ca.horzcat(ca.mtimes(A, S), B))
        blocks.append(ca.horzcat(S, ca.MX(n, (T - k - 1) * nu)))
    return maps, blocks


def rows_by_moments(system: CompiledSystem, risk_rows_of, moments: list, extra: Any = None):
    """The chance-constraint rows' derivative in the moments m(1..T), evaluated at ``moments``
    (each row depends on the moments of its own step only) and at the NLP's ``extra``
    variables where the rows have some (certificates, the mission's allocation)."""
    T, n = system.steps, system.size
    symbols = [ca.MX.sym(f"m{k}", n) for k in range(1, T + 1)]
    rows = ca.vertcat(*risk_rows_of(lambda k: symbols[k - 1] if k else ca.DM(system.m0)))
    stacked = ca.vertcat(*symbols)
    inputs = [stacked] + ([extra] if extra is not None else [])
    by_moments = ca.Function("rows_by_moments", inputs, [ca.jacobian(rows, stacked)])
    return by_moments(ca.vertcat(*moments[1:]), *inputs[1:])


def _multiple_shooting_jacobian(system: CompiledSystem, fns: StepFunctions, moments: list, U,
                                scale: np.ndarray, risk_rows_of, has_rows: bool, extra: Any = None):
    """The Jacobian of multiple shooting's constraints from the same per-step maps: the
    defect d_k = m_next(m_k, u_k)[1:] / s_k+1 - z_k has the blocks B_k / s_k+1 (in u_k),
    A_k[1:, 1:] scaled (in z_k-1) and -I (in z_k); a chance-constraint row has its
    derivative in the moments of its step times diag(s). CasADi's AD sweeps the whole
    mapped step once per colour of the Jacobian instead."""
    T, nu, n = system.steps, len(system.controls), system.size
    prev = ca.horzcat(*moments[:T])
    times = ca.DM(system.input_matrix())
    A_all, B_all = fns.sensitivity.map(T)(prev, U, times)
    A_all = ca.horzcat(*[shift_at(system, k, A_all[:, k * n:(k + 1) * n]) for k in range(T)])
    B_all = ca.horzcat(*[shift_at(system, k, B_all[:, k * nu:(k + 1) * nu]) for k in range(T)])
    inv = [ca.diag(ca.DM(1.0 / scale[k])) for k in range(T)]
    Ju = ca.diagcat(*[ca.mtimes(inv[k], B_all[1:, k * nu:(k + 1) * nu]) for k in range(T)])
    m = n - 1
    lower = [ca.mtimes(ca.mtimes(inv[k], A_all[1:, k * n + 1:(k + 1) * n]), ca.diag(ca.DM(scale[k - 1])))
             for k in range(1, T)]
    Jz: Any = -ca.DM.eye(m * T)
    if lower:
        Jz = Jz + ca.vertcat(ca.MX(m, m * T), ca.horzcat(ca.diagcat(*lower), ca.MX(m * (T - 1), m)))
    J = ca.horzcat(Ju, Jz)
    if has_rows:
        into_z = ca.diagcat(*[ca.vertcat(ca.DM(1, m), ca.diag(ca.DM(scale[k]))) for k in range(T)])
        risk = ca.mtimes(rows_by_moments(system, risk_rows_of, moments, extra), into_z)
        J = ca.vertcat(J, ca.horzcat(ca.MX(risk.shape[0], T * nu), risk))
    return J
