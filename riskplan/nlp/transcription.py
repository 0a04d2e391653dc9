"""CasADi transcriptions of a compiled moment system.

Both transcriptions share one CasADi step function (:mod:`riskplan.nlp.steps`):

- single shooting: the controls are the only variables; the moments are expressions of
  them (few variables, nests T deep);
- multiple shooting: the moments of every step (about the start) are variables too, scaled
  by their magnitude along the initial guess, tied by the step function (sparse, grows
  linearly with T).

A chance constraint at a step is the row ``E[q]/s - kappa*sqrt(E[q^2]/s^2 + delta) >= 0``
(see :mod:`riskplan.bounds`), with s the root mean square of q along the initial
guess: the probability is unchanged by a positive scale, but IPOPT's tolerances are absolute.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import casadi as ca
import numpy as np

from riskplan import bounds
from riskplan.compile.model import CompiledSystem
from riskplan.nlp.central import VARIABLES
from riskplan.nlp.extras import Extras, appended, certificate_starts, full_value, one_square_value, row_scales
from riskplan.nlp.hessian import single_shooting_builder
from riskplan.nlp.means import MeanMultipleShooting, MeanShooting
from riskplan.nlp.shooting import TRANSCRIPTIONS, Transcription
from riskplan.nlp.steps import StepFunctions, functionals, moment_columns, step_functions

DELTA = 1e-10
#: single shooting where the controls move only the means (riskplan.nlp.means)
MEANS = MeanShooting()
#: multiple shooting there: the means are the variables beside the controls
MEAN_VARIABLES = MeanMultipleShooting()
#: weight of the penalty that keeps the NLP from accepting impossible moments
#: (E[q^2] < E[q]^2, a negative variance), on the scaled rows
IMPOSSIBLE_MOMENTS = 1e6


@dataclass
class RiskRow:
    """One chance constraint at one step, as it sits in the NLP's g vector."""

    constraint: int
    step: int
    row: int
    kappa: float
    scale: float


@dataclass
class Program:
    """An NLP ready for ``casadi.nlpsol``, and how to read its solution."""

    transcription: str
    x: Any
    f: Any
    g: Any
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    x0: np.ndarray
    risk_rows: list[RiskRow]
    n_controls: int
    steps: int
    constraint_tolerance: float = bounds.CONSTRAINT_TOLERANCE
    #: multiple shooting: z = m / scale (central: the means', the angles' reference, the moments')
    moment_scale: np.ndarray | None = None
    tau: bool = False                        # a trailing max-min variable
    n_dynamics: int = 0                      # leading rows of g that are equalities (dynamics defects first)
    jac_g: Any = None                        # the hand-written constraint Jacobian, if any
    hess_lag: Any = None                     # the hand-written Hessian of the Lagrangian, if any
    allocation0: np.ndarray = field(default_factory=lambda: np.zeros(0))  # mission risk: start of the deltas
    #: constraints with one-square variables (last in x) and their rows' scales
    certificates: dict[int, np.ndarray] = field(default_factory=dict)
    #: those of them with the full certificate's polynomials instead
    full: frozenset[int] = frozenset()
    #: builds the hand-written Hessian of the Lagrangian when an exact-Hessian solver is first
    #: made (single shooting: see riskplan.nlp.hessian.single_shooting_hessian)
    hessian_builder: Callable[[], Any] | None = None
    #: the transcription's variables when they are not its registry entry's (a
    #: Transcription.fallback, see riskplan.nlp.central)
    variant: Transcription | None = None
    #: the controls it was built about (its variables' scales and rows' scales come from them):
    #: the same problem built about them again takes this one's iterates and multipliers
    guess: np.ndarray | None = None

    def exact_hessian(self) -> Any:
        """The hand-written Hessian of the Lagrangian, if any (built once, on first use)."""
        if self.hess_lag is None and self.hessian_builder is not None:
            self.hess_lag, self.hessian_builder = self.hessian_builder(), None
        return self.hess_lag

    @property
    def method(self) -> Transcription:
        return self.variant or TRANSCRIPTIONS[self.transcription]

    @property
    def size(self) -> tuple[int, int]:
        return int(self.x.numel()), int(self.g.numel())

    def start(self, system: CompiledSystem, controls: np.ndarray) -> np.ndarray:
        """The NLP's initial point for a control sequence (moments propagated exactly)."""
        controls = np.asarray(controls, dtype=float).reshape(self.steps, self.n_controls)
        tail = [-1.0] if self.tau else []
        parts: list[Any] = [self.method.start(system, self, controls), tail, self.allocation0]
        if self.certificates:  # the best one-square coefficients at this start's moments
            own = self.method.system_for(system)
            with np.errstate(all="ignore"):
                moments = own.propagate(controls)
            parts.append(certificate_starts(own, self.certificates, moments, self.full))
        return np.concatenate(parts)

    def controls_of(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x, dtype=float).ravel()[: self.steps * self.n_controls].reshape(
            self.steps, self.n_controls)


@dataclass
class Objective:
    """What to minimise: the problem's cost (``cost``), or for phase 1 minus the ratio
    E[q]/sqrt(E[q^2]) of one constraint row (``ratio``: what the bound needs); or
    (``maxmin``) minus a variable tau that replaces kappa in every row of
    the constraints ``shared``: the largest ratio that all of them reach at once."""

    kind: str = "cost"
    constraint: int = -1
    row: int = 0
    regularization: float = 0.0
    shared: tuple[int, ...] = ()


def _risk_terms(system: CompiledSystem, moments_at, guess_moments: np.ndarray,
                selected: list[int] | None, risks: dict[int, float] | None,
                shared: dict[int, Any] | None = None, form: str = "sqrt",
                tolerance: float = bounds.CONSTRAINT_TOLERANCE, widen: float = 1.0,
                allocated: dict[int, Any] | None = None, certificates: dict[int, Any] | None = None,
                pieces: list[Any] | None = None, full: dict[int, Any] | None = None,
                equalities: list[Any] | None = None):
    """Rows of the chance constraints, each aiming at its risk less a margin
    (:func:`~riskplan.bounds.target_risk`), in the row ``form`` (one of
    :data:`~riskplan.bounds.base.ROW_FORMS`): the sqrt row, or for multiple shooting, whose
    iterates do not obey the dynamics (E[q^2] may be negative there and the sqrt row has a
    corner), the quadratic pair E[q]^2 - kappa^2 E[q^2] >= 0, E[q] >= 0, or the smooth row.
    Moments with E[q^2] < E[q]^2 are no distribution's: in the sqrt row a smooth penalty on
    the negative variance makes the rows reject them. A moments bound (order > 2) with its
    ``certificates`` variables is the one-square row (see :func:`_one_square_value`); with
    ``full`` variables, the full certificate's row, whose coefficient matching goes to
    ``equalities``.
    ``pieces`` (a list) receives, per constraint, what its rows are made of, in their order:
    (constraint, row scales, kappa, mean, second, number of parts, row form)."""
    rows: list[RiskRow] = []
    exprs = []
    for ci, c in enumerate(system.constraints):
        if selected is not None and ci not in selected:
            continue
        risk = risks.get(ci, c.risk) if risks else c.risk

        def target_of(risk: float, ci: int = ci) -> Any:
            if allocated and ci in allocated:  # each step's risk is an NLP variable (mission risk)
                delta = allocated[ci]
                return ca.fmax(delta - widen * bounds.margin_unit(delta, tolerance), 0.5 * delta)
            return bounds.target_risk(risk, tolerance, widen)

        if allocated and ci in allocated:
            kap = bounds.get(c.bound).kappa_expr(target_of(risk))
        else:
            kap = shared[ci] if shared and ci in shared else bounds.kappa(
                bounds.target_risk(risk, tolerance, widen), c.bound)
        # all steps of a constraint at once: column r of M is the moment vector at its step
        scale = row_scales(c, guess_moments)
        M = moment_columns(moments_at, c.steps)
        value = _certificate_value(c, ci, M, scale, certificates, full, equalities)
        if value is not None:
            exprs.append(target_of(risk) - value)
            rows += [RiskRow(ci, k, r, float("nan"), float(scale[r])) for r, k in enumerate(c.steps)]
            continue
        mean = functionals(M, c.mean / scale[:, None]).T
        second = functionals(M, c.second / scale[:, None] ** 2).T
        fixed = kap if isinstance(kap, float) else float("nan")
        block = [RiskRow(ci, k, r, fixed, float(scale[r])) for r, k in enumerate(c.steps)]
        # multiple shooting's iterates off the dynamics carry inconsistent moments until the
        # defects vanish; there the moments are single shooting's, and the certification checks them
        parts = bounds.get(c.bound).rows(mean, second, kap, form, DELTA, IMPOSSIBLE_MOMENTS)
        if pieces is not None:
            pieces.append((c, scale, kap, mean, second, len(parts), form))
        exprs += parts
        rows += block * len(parts)
    return rows, exprs


def _certificate_value(c: Any, ci: int, M: Any, scale: np.ndarray, certificates: dict[int, Any] | None,
                       full: dict[int, Any] | None, equalities: list[Any] | None) -> Any:
    """E[g(q)] at each step of a moments-bound constraint with certificate variables: the
    full certificate's (its coefficient matching appended to ``equalities``) or the
    one-square one's; None for a constraint without them."""
    if c.order <= 2:
        return None
    if full and ci in full:
        value, matched = full_value(c, M, scale, full[ci])
        assert equalities is not None, "the full certificate's rows need a place"
        equalities += matched
        return value
    if certificates is not None and ci in certificates:
        return one_square_value(c, M, scale, certificates[ci])
    return None


def expected_cost(system: CompiledSystem, fns: StepFunctions, moments_at, U) -> Any:
    """The expected cost from the moments of each step: symbolic in the NLP, a number for
    numeric moments and controls (``U`` has shape (n_controls, T)). A stage cost of the
    controls alone multiplies only E[1] = 1 (moment 0): it is given that constant, so that the
    objective is not a function of the propagated moments (in single shooting its gradient
    went back through every step: underwater_feasible with the moments bound, 7.5 ms of a
    45 ms iteration)."""
    total: Any = 0
    if len(system.stage_cost["coefs"]):
        controls_only = not np.any(system.stage_cost["cols"]) and not any(system.basis[0])
        unit = ca.DM.eye(system.size)[:, 0]
        for k in range(system.steps):
            total = total + fns.stage(unit if controls_only else moments_at(k), U[:, k], system.step_inputs(k))
    if np.any(system.terminal_cost):
        total = total + ca.dot(ca.sparsify(ca.DM(system.terminal_cost)), moments_at(system.steps))
    return total


def _objective(system: CompiledSystem, fns: StepFunctions, objective: Objective, moments_at, U):
    if objective.kind == "cost":
        f = expected_cost(system, fns, moments_at, U)
    else:
        c = system.constraints[objective.constraint]
        k = c.steps[objective.row]
        m = moments_at(k)
        mean = ca.dot(ca.sparsify(ca.DM(c.mean[objective.row])), m)
        second = ca.dot(ca.sparsify(ca.DM(c.second[objective.row])), m)
        f = -mean / ca.sqrt(ca.fmax(second, 1e-300))
    if objective.regularization:
        f = f + objective.regularization * ca.sumsqr(U) / max(U.numel(), 1)
    return f


def build(system: CompiledSystem, transcription: str, guess: np.ndarray,
          objective: Objective | None = None, constraints: list[int] | None = None,
          risks: dict[int, float] | None = None, widen: float = 1.0, full: frozenset[int] = frozenset(),
          variables: str | None = None) -> Program:
    """The NLP of ``system``: ``guess`` has shape (T, n_controls); ``constraints`` selects
    chance constraints by index (default all); ``risks`` overrides their risk levels;
    ``widen`` multiplies the margin below each risk; moments-bound constraints in ``full`` get
    the full certificate; ``variables`` names other variables (``VARIABLES``, a ``fallback``;
    "moments": the transcription's own where the means would be taken)."""
    objective, method = objective or Objective(), _method(system, transcription, variables)
    system = method.system_for(system)
    fns = step_functions(system)
    T, nu = system.steps, len(system.controls)
    guess = np.asarray(guess, dtype=float).reshape(T, nu)
    with np.errstate(all="ignore"):
        guess_moments = system.propagate(guess)
    Uflat = ca.MX.sym("u", T * nu)
    U = ca.reshape(Uflat, nu, T)
    layout = method.layout(system, fns, guess, guess_moments, Uflat, U)
    x, lbx, ubx, x0, moments_at, g_dyn = layout.x, layout.lbx, layout.ubx, layout.x0, layout.moments_at, layout.g_dyn

    shared, tau = None, ca.MX.sym("tau")
    if objective.kind == "maxmin":
        shared = {ci: tau for ci in objective.shared}
        x, lbx, ubx, x0 = appended((x, lbx, ubx, x0), tau, [-1.0], [1.0], [-1.0])
    tolerance = _tolerance(system, constraints, risks)
    extra = Extras.of(system, (x, lbx, ubx, x0), objective, constraints, risks, tolerance, widen, guess_moments,
                      full)
    x, lbx, ubx, x0 = extra.variables
    allocated, mission_rows, certificates = extra.allocated, extra.mission_rows, extra.certificates

    def risk_rows_of(at):  # the rows of g after the equalities, as functions of the moments
        return _risk_terms(system, at, guess_moments, constraints, risks, shared, form=method.row_form,
                           tolerance=tolerance, widen=widen, allocated=allocated, certificates=certificates,
                           full=extra.full, equalities=[])[1] + mission_rows

    pieces: list[Any] = []   # what the chance rows are made of (multiple shooting's Hessian)
    matched: list[Any] = []  # the full certificates' coefficient matching (= 0)
    rows, risk_exprs = _risk_terms(system, moments_at, guess_moments, constraints, risks, shared,
                                   form=method.row_form, tolerance=tolerance, widen=widen,
                                   allocated=allocated, certificates=certificates, pieces=pieces,
                                   full=extra.full, equalities=matched)
    risk_exprs, rows = risk_exprs + mission_rows, rows + [RiskRow(-1, 0, 0, float("nan"), 1.0)] * len(mission_rows)
    f = (-tau + objective.regularization * ca.sumsqr(U) / max(U.numel(), 1) if objective.kind == "maxmin"
         else _objective(system, fns, objective, moments_at, U))
    g, lbg, ubg, n_dyn = _constraints_of(g_dyn + matched, risk_exprs)
    jac_g = None  # the transcription's own variables by hand, the appended ones by CasADi's AD
    if objective.kind != "maxmin" and method.own_jacobian and (risk_exprs or n_dyn):
        J = _with_equalities(method.jacobian(system, fns, layout, U, risk_rows_of, bool(risk_exprs), extra.symbols),
                             g_dyn, matched, g, extra.symbols)
        jac_g = ca.Function("jac_g", [x, ca.MX.sym("p", 0, 1)], [g, J], ["x", "p"], ["g", "jac_g_x"])
    hess_lag = (_hessian(system, fns, layout, U, f, pieces, n_dyn, g) if jac_g is not None and extra.symbols is None
                and method is TRANSCRIPTIONS["multiple"] and objective.kind == "cost" else None)
    builder = None if jac_g is None or method is not TRANSCRIPTIONS["single"] or objective.kind != "cost" else (
        single_shooting_builder(system, fns, layout, U, x, extra.symbols, partial(_objective, system, fns, objective),
                                matched, risk_rows_of, int(g.numel())))
    return Program(transcription, x, f, g, lbx, ubx, lbg, ubg, x0, rows, nu, T, tolerance, layout.moment_scale,
                   objective.kind == "maxmin", n_dyn, jac_g, hess_lag, extra.allocation0, extra.scales,
                   frozenset(extra.full), builder, None if method is TRANSCRIPTIONS[transcription] else method,
                   guess)



def _method(system: CompiledSystem, transcription: str, variables: str | None) -> Transcription:
    """The transcription's variables: its own, the ``variables`` it falls back to, or where the
    controls move only the means, the NLP written through them (single shooting above the
    moment budget, multiple shooting always)."""
    if transcription not in TRANSCRIPTIONS:
        raise ValueError(transcription)
    if variables == "moments":   # the transcription's own, where the means would otherwise be taken
        return TRANSCRIPTIONS[transcription]
    if variables:
        return VARIABLES[variables]
    method = TRANSCRIPTIONS[transcription]
    if method is TRANSCRIPTIONS["single"] and MEANS.applies(system):
        return MEANS
    return MEAN_VARIABLES if method is TRANSCRIPTIONS["multiple"] and MEAN_VARIABLES.applies(system) else method


def _hessian(system: CompiledSystem, fns: StepFunctions, layout: Any, U: Any, f: Any, pieces: list[Any], n_dyn: int,
             g: Any) -> Any:
    """Multiple shooting's Hessian of the Lagrangian with the dynamics' blocks by hand (see
    riskplan.nlp.hessian; it takes each chance row in its form, elementwise in E[q] and
    E[q^2])."""
    from riskplan.nlp.hessian import multiple_shooting_hessian

    return multiple_shooting_hessian(system, fns, layout, U, f, pieces, n_dyn, int(g.numel()))


def _with_equalities(J: Any, defects: list[Any], matched: list[Any], g: Any, extra: Any) -> Any:
    """The transcription's Jacobian (defects, then chance rows) with zero rows for the
    certificates' coefficient matching between them (it involves no control or moment), and
    the columns of the ``extra`` variables by CasADi's AD."""
    n_defects, n_matched = int(sum(d.numel() for d in defects)), int(sum(r.numel() for r in matched))
    if n_matched:
        J = ca.vertcat(J[:n_defects, :], ca.MX(n_matched, J.shape[1]), J[n_defects:, :])
    return J if extra is None else ca.horzcat(J, ca.jacobian(g, extra))


def _tolerance(system: CompiledSystem, constraints: list[int] | None, risks: dict[int, float] | None) -> float:
    """IPOPT's constraint tolerance for the selected constraints' risks (and the mission's)."""
    return bounds.constraint_tolerance(
        [risks.get(ci, c.risk) if risks else c.risk for ci, c in enumerate(system.constraints)
         if constraints is None or ci in constraints] + ([system.mission_risk] if system.mission_risk else []))


def _constraints_of(dynamics: list[Any], rows: list[Any]) -> tuple[Any, np.ndarray, np.ndarray, int]:
    """g = [dynamics defects and other equalities (= 0); risk rows (>= 0)], its bounds, and
    the equalities' count."""
    parts = dynamics + ([ca.vertcat(*rows)] if rows else [])
    n_dyn = int(sum(p.numel() for p in dynamics))
    n_rows = int(sum(r.numel() for r in rows))
    g = ca.vertcat(*parts) if parts else ca.MX(0, 1)
    return (g, np.zeros(n_dyn + n_rows), np.concatenate([np.zeros(n_dyn), np.full(n_rows, np.inf)]), n_dyn)


def auto_transcription(system: CompiledSystem, near: bool = False) -> str:
    """Single shooting from the ordinary starts: measured, it is the faster of the two on
    every shipped problem and horizon tried from them (underwater at T = 80: 1.4 s against
    5.0 s; ground vehicle, whose 155 moments make the multiple-shooting KKT blocks costly
    to factor: 0.3 s against 17 s at T = 40).

    From a start ``near`` the plan (a coarse horizon's, see :mod:`riskplan.solve.coarse`)
    both take a few Newton steps, and the cost of a step decides: single shooting's KKT
    matrix is dense in the T * (controls + chance rows per step) unknowns, multiple
    shooting's is block-banded with T blocks of (moments + controls). The factor
    ``MULTIPLE_OVERHEAD`` puts the crossover where it was measured (warm solve processes,
    single against multiple): underwater_feasible from its 10-step plan at T = 80 1.95 s /
    2.81 s, T = 160 6.04 s / 5.66 s, T = 320 24.6 s / 12.4 s; the ground vehicle (155
    moments) at T = 80: 2.2 s / 31.5 s.

    Where the controls move only the means (``CompiledSystem.in_means``), multiple shooting's
    variables are the means (:class:`riskplan.nlp.means.MeanMultipleShooting`) and it is the
    faster from every start measured (see the README's Method section)."""
    if system.in_means:
        return "multiple"
    if not near:
        return "single"
    T, nu, n = system.steps, len(system.controls), system.size
    rows = sum(len(c.steps) for c in system.constraints) / max(T, 1)
    dense = (T * (nu + rows)) ** 3 / 3.0
    banded = MULTIPLE_OVERHEAD * T * (n + nu) ** 3
    return "multiple" if banded < dense else "single"


#: see :func:`auto_transcription`
MULTIPLE_OVERHEAD = 5.0
