"""The final word on a plan: its bounds re-evaluated at the returned controls, with a
rounding-error bound, and certified only where the bound plus that error is within the risk.

The moments are propagated once more about the plan's own deterministic twin (the best
conditioned coordinates riskplan has), in double precision as in the NLP and again in
extended precision; their difference e estimates the rounding error (an a-priori bound
is useless here: for rotations |A| grows geometrically while A does not). A probe with
every transition coefficient perturbed by the stated accuracy of the noise moments adds
their effect. For E[q] = a . m the error is |a| e + g |a| |m| + err(a) |m|, where err(a) is the rounding
bound of the row coefficients carried through their evaluation at the reference
(:class:`~riskplan.compile.poly.BatchPoly`). A constraint is
certified at a step only if

- E[q] and E[q^2] are finite, E[q] minus its error is positive, and
- the moments are moments of some distribution: E[q^2] >= E[q]^2 within the errors (the
  Hankel matrix [[1, E q], [E q, E q^2]] is positive semidefinite), and
- the bound at the worst corner of the error box (E[q] lowest, E[q^2] highest) is within
  the risk.

Anything else certifies nothing at that step (bound 1), with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from riskplan import bounds
from riskplan.compile.centre import recentred
from riskplan.compile.model import CompiledSystem
from riskplan.solve.rows import UNIT, centred_moments, row_values


@dataclass
class ConstraintCertificate:
    name: str
    kind: str
    bound: str
    risk: float
    steps: list[int]
    values: np.ndarray          # the bound from the moments as computed
    upper: np.ndarray           # the bound at the worst corner of the error box (1 if nothing certified)
    mean_error: np.ndarray
    second_error: np.ndarray
    reasons: dict[int, str] = field(default_factory=dict)  # step -> why nothing is certified there
    mean: np.ndarray | None = None      # E[q] and E[q^2] at each step
    second: np.ndarray | None = None
    order: int = 2
    certificates: list[Any] | None = None   # moments bound: per step, the polynomial g (or None)
    moment_errors: np.ndarray | None = None  # moments bound: (steps, order + 1) errors of E[q^j]
    centred: list[dict[str, Any] | None] | None = None  # moments bound: per step, g about E[q] (rows.centred_moments)

    @property
    def well_conditioned(self) -> bool:
        """Moments known to WELL_CONDITIONED relative accuracy at every step."""
        if self.mean is None or self.second is None:
            return False
        return bool(np.all(self.mean_error <= WELL_CONDITIONED * np.abs(self.mean))
                    and np.all(self.second_error <= WELL_CONDITIONED * np.abs(self.second)))

    @property
    def certified(self) -> bool:
        return bool(np.all(self.upper <= self.risk))

    @property
    def worst_step(self) -> int:
        return int(self.steps[int(np.argmax(self.upper / max(self.risk, 1e-300)))])

    def to_json(self) -> dict[str, Any]:
        k = self.worst_step
        r = self.steps.index(k)
        out: dict[str, Any] = {
            "certified": self.certified, "bound": self.bound, "risk": self.risk, "step": k,
            "value": _finite(self.values[r]), "upper": _finite(self.upper[r]),
            "error": _finite(float(self.upper[r] - self.values[r])),
            "moment_error": {"mean": _finite(self.mean_error[r]), "second": _finite(self.second_error[r])},
        }
        if self.order > 2:
            out["order"] = self.order
            certificate = (self.certificates or [None] * len(self.steps))[r]
            if certificate is not None:   # fewer where the higher moments' errors were too large
                out["moments_used"] = len(certificate.moments) - 1
        if self.reasons:
            out["not_certified"] = {str(step): why for step, why in sorted(self.reasons.items())}
        return out


@dataclass
class Certification:
    system: CompiledSystem            # the system centred on the plan
    moments: np.ndarray
    errors: np.ndarray
    constraints: list[ConstraintCertificate]

    @property
    def certified(self) -> bool:
        return all(c.certified for c in self.constraints) and self.mission_certified

    @property
    def mission_bound(self) -> float | None:
        """Boole's bound on Prob(any obstacle at any step): the sum of every obstacle's
        certified per-step bounds (None without a mission risk)."""
        if self.system.mission_risk is None:
            return None
        return float(sum(np.sum(c.upper) for c in self.constraints if c.kind == "obstacle"))

    @property
    def mission_certified(self) -> bool:
        bound = self.mission_bound
        return bound is None or bound <= float(self.system.mission_risk)  # type: ignore[arg-type]

    def widen_to_cover(self, floor: float = 100.0) -> float:
        """The ``widen`` of :func:`riskplan.bounds.target_risk` (at least ``floor``) whose margin
        below each risk is twice the error this certification added where it fell short: a
        plan can miss its bounds by their error estimate, not by IPOPT's tolerance (aerial
        with the moments bound at order 6: errors up to 3.4e-5 against a margin of 7.4e-8).
        With a mission risk, each step's risk is an allocated share, so the margin is sized
        without its relative part."""
        mission = self.system.mission_risk
        tolerance = bounds.constraint_tolerance([c.risk for c in self.constraints] + ([mission] if mission else []))
        need = floor
        for c in self.constraints:
            short = (c.upper > c.risk) & (c.values <= c.risk) & (c.upper < 1.0)
            if np.any(short):
                unit = bounds.margin_unit(0.0 if mission else c.risk, tolerance)
                need = max(need, 2.0 * float(np.max((c.upper - c.values)[short])) / unit)
        if not self.mission_certified:
            error = sum(float(np.sum(c.upper - c.values)) for c in self.constraints if c.kind == "obstacle")
            need = max(need, 2.0 * error / bounds.margin_unit(float(mission), tolerance))  # type: ignore[arg-type]
        return need

    def risk_bounds(self) -> dict[str, Any]:
        obstacles: dict[str, list[float]] = {}
        goal = None
        for c in self.constraints:
            if c.kind == "goal":
                goal = float(c.upper[0])
            else:
                obstacles[c.name] = [float(v) for v in c.upper]
        out: dict[str, Any] = {"obstacles": obstacles, "goal": goal}
        if self.mission_bound is not None:
            out["mission"] = self.mission_bound
        return out

    def certificates_json(self) -> dict[str, Any]:
        """Per moments-bound constraint and step: the polynomial g (powers of q) with g >= 0
        and g >= 1 on q <= 0, the moments E[q^j] it was evaluated at, their error estimate,
        and the bound E[g(q)] plus the error that was certified."""
        out: dict[str, Any] = {}
        for c in self.constraints:
            if c.certificates is None:
                continue
            steps = {}
            assert c.moment_errors is not None
            for r, k in enumerate(c.steps):
                cert = c.certificates[r]
                if cert is not None:
                    steps[str(k)] = {**cert.to_json(), "moment_error": [float(v) for v in c.moment_errors[r]],
                                     "bound": float(c.upper[r])}
                    if c.centred is not None and c.centred[r] is not None:
                        steps[str(k)]["centred"] = c.centred[r]
            out[c.name] = {"order": c.order, "risk": c.risk, "steps": steps}
        return out

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {c.name: c.to_json() for c in self.constraints}
        if self.mission_bound is not None:
            out["mission"] = {"bound": self.mission_bound, "risk": self.system.mission_risk,
                              "certified": self.mission_certified,
                              "how": "Boole's inequality: the sum of the obstacles' certified per-step bounds"}
        return out


EXTENDED = np.longdouble
#: extended precision is usable only where it is wider than double (x86-64: 64-bit mantissa)
HAS_EXTENDED = float(np.finfo(EXTENDED).eps) < 1e-17


def _propagate(system: CompiledSystem, features: list[np.ndarray], dtype: Any) -> np.ndarray:
    """m(k), k = 0..T, in ``dtype`` arithmetic from the feature values of every step."""
    n = system.size
    groups = system.shared()
    by_row = np.argsort(groups.entry_rows, kind="stable")
    rows, cols = groups.entry_rows[by_row], groups.entry_cols[by_row]
    starts = np.flatnonzero(np.r_[True, rows[1:] != rows[:-1]])
    shift = system.shift_pattern
    if system.shifts is not None and system.reference is not None:
        s_order = np.argsort(shift["rows"], kind="stable")
        s_rows, s_cols = shift["rows"][s_order], shift["cols"][s_order]
        s_starts = np.flatnonzero(np.r_[True, s_rows[1:] != s_rows[:-1]])
        r = system.reference[:, [system.states.index(x) for x in system.shifted]].astype(dtype)
        steps = r[:-1] - r[1:]
        s_coefs = shift["coefs"][s_order].astype(dtype)
        s_exps = shift["exps"][s_order]
        # each power once (s_exps has 10,626 rows of powers up to 20 on underwater_feasible:
        # elementwise powl took 6.5 ms a step, half of the propagation); the same values
        powers, columns = np.arange(int(s_exps.max(initial=0)) + 1), np.arange(s_exps.shape[1])[None, :]
    m = np.zeros((system.steps + 1, n), dtype=dtype)
    m[0] = system.m0.astype(dtype)
    with np.errstate(all="ignore"):
        for k in range(system.steps):
            F = features[k]
            v = np.zeros(n, dtype=dtype)
            v[rows[starts]] = np.add.reduceat(groups.entries(F)[by_row] * m[k][cols], starts)
            if system.shifts is None:
                m[k + 1] = v
                continue
            values = s_coefs * np.prod((steps[k][:, None] ** powers)[columns, s_exps], axis=1)
            m[k + 1][s_rows[s_starts]] = np.add.reduceat(values * v[s_cols], s_starts)
    return m


def _coefficient_effect(system: CompiledSystem, controls: np.ndarray, m: np.ndarray, errors: np.ndarray) -> np.ndarray:
    """The first-order change of m(k) when every term of the transition's shared polynomials
    (riskplan.compile.groups) moves by its ``errors``: delta(k+1) = S_k (A_k delta(k) + dA_k
    m(k)), delta(0) = 0. Computed directly rather than as the difference of two propagations,
    so that nothing cancels and double precision is enough."""
    groups = system.shared()
    rows, cols = groups.entry_rows, groups.entry_cols
    magnitude = np.abs(groups.entry_scale)
    delta = np.zeros_like(m)
    for k in range(system.steps):
        F = system.feature_values(controls[k], k)
        A = groups.entries(F)
        dA = magnitude * groups.polynomials(F, errors)[groups.entry_group]
        moved = A * delta[k][cols] + dA * m[k][cols]
        delta[k + 1] = system.shift(k, np.bincount(rows, weights=moved, minlength=system.size))
    return delta


def propagate_with_error(system: CompiledSystem, controls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Moments m(k) in double precision and an estimate of their error, k = 0..T: the
    difference to the same propagation in extended precision (rounding), plus three times
    the change that perturbing every transition coefficient by its stated accuracy makes
    (the noise moments' own error, or the compiler's where its sums cancelled: see
    :func:`riskplan.compile.groups.coefficient_accuracy`; and the rounding of writing each
    entry as a shared polynomial scaled), to first order. Where no extended type exists, a
    margin of 1000 units of rounding instead of the first part."""
    controls = np.asarray(controls, dtype=float).reshape(system.steps, -1)
    m = system.propagate(controls)
    wide = EXTENDED if HAS_EXTENDED else np.float64
    features = [system.feature_values(controls[k], k, wide) for k in range(system.steps)]
    exact = _propagate(system, features, wide)
    # a fixed pseudo-random sign per coefficient (Knuth's multiplicative hash; numpy.random
    # costs 13 ms to import)
    errors = system.shared().poly_errors
    hashed = (np.arange(len(errors), dtype=np.uint64) * np.uint64(2654435761)) % np.uint64(2**32)
    signs = np.where(hashed < 2**31, 1.0, -1.0)
    with np.errstate(all="ignore"):  # moments that overflow are judged by the certification
        effect = _coefficient_effect(system, controls, m, errors * signs)
        error = np.abs(m - exact).astype(float) + 3.0 * np.abs(effect)
        if not HAS_EXTENDED:
            error += 1e3 * UNIT * np.abs(m)
    return m, error


#: below this relative error the coordinates the NLP was built in are good enough to certify in
WELL_CONDITIONED = 1e-8


def certify(system: CompiledSystem, controls: np.ndarray) -> Certification:
    """Every chance constraint's bound at ``controls``, with its error and verdict: in the
    coordinates ``system`` is centred in when the error estimate there is small (the plan
    stayed near its reference) and that certifies, else about the plan's own twin, whose
    smaller errors can certify what the first could not (either certification is sound on
    its own: a point robot 3 km out at risk 0.001, order 8, was 1e-7 over the risk in the
    NLP's coordinates and certified about its own twin)."""
    first = _certify_in(system, controls)
    well = all(c.well_conditioned for c in first.constraints)
    if well and first.certified:
        return first
    own = _certify_in(recentred(system, controls), controls)
    return own if own.certified or not well else first


def _certify_in(system: CompiledSystem, controls: np.ndarray) -> Certification:
    m, e = propagate_with_error(system, controls)
    out = []
    for c in system.constraints:
        if c.order > 2:
            out.append(_moments_certificate(c, m, e))
            continue
        mean, mean_err = row_values(c.mean, c.mean_mag, m, e, c.steps)
        second, second_err = row_values(c.second, c.second_mag, m, e, c.steps)
        values = np.asarray(bounds.risk_bound(mean, second, c.bound), dtype=float)
        upper, reasons = worst_case_bound(mean, second, mean_err, second_err, c.bound)
        out.append(ConstraintCertificate(
            c.name, c.kind, c.bound, c.risk, list(c.steps), values, upper, mean_err, second_err,
            {c.steps[r]: why for r, why in reasons.items()}, mean, second,
        ))
    return Certification(system, m, e, out)


def _moments_certificate(c: Any, m: np.ndarray, e: np.ndarray) -> ConstraintCertificate:
    """The moments bound at every step: ``values`` is the best bound from E[q^j], j <= order
    (Chebyshev-Markov-Stieltjes), ``upper`` what a certificate polynomial g proves with the
    moments' errors. Both the check that the moments are moments of a distribution (their
    Hankel matrix positive definite within their errors) and the proof are made in q - E[q]
    (:func:`riskplan.solve.rows.centred_moments`): the same polynomial, its coefficients g(q) = sum_i h_i (q - c)^i, and
    E[g(q)] + sum_i |h_i| err(E[(q - c)^i]). Nothing is certified where the moments are not
    finite or not the moments of a distribution."""
    from riskplan.bounds import moments as mb

    columns = [row_values(c.powers[:, j, :], c.powers_mag[:, j, :] if c.powers_mag is not None else None,
                           m, e, c.steps) for j in range(c.order + 1)]
    E = np.stack([v for v, _ in columns], axis=1)
    err = np.stack([x for _, x in columns], axis=1)
    about = np.where(np.isfinite(E[:, 1]), E[:, 1], 0.0)
    EY, errY = centred_moments(c, about, m, e)
    R = len(c.steps)
    values, upper = np.ones(R), np.ones(R)
    reasons: dict[int, str] = {}
    certificates: list[Any] = [None] * R
    centred: list[dict[str, Any] | None] = [None] * R
    for r in range(R):
        moments = E[r]
        if not (np.all(np.isfinite(moments)) and np.all(np.isfinite(EY[r])) and np.all(np.isfinite(errY[r]))):
            reasons[c.steps[r]] = "moments are not finite"
            continue
        used = _usable_moments(EY[r], errY[r])
        if used is None:
            reasons[c.steps[r]] = ("the Hankel matrix of the moments of q is not positive definite within their "
                                   "error: not the moments of a distribution")
            continue
        moments = moments[:used]
        values[r] = mb.best_bound(moments)
        if values[r] >= 1.0 - 1e-12 and moments[1] <= 0:  # 1 within the bound's own rounding
            reasons[c.steps[r]] = ("E[q] <= 0, where no bound from these moments is below 1: the mean of q is on "
                                   "the wrong side of 0 (for a goal region, the state's spread may exceed it)")
            continue
        cert = mb.certificate(moments)
        if cert is None:
            reasons[c.steps[r]] = "no certificate polynomial found at these moments"
            continue
        certificates[r] = cert
        h = mb.shifted_coefficients(cert.g, float(about[r]))
        y, ey = EY[r][: len(h)], errY[r][: len(h)]
        # the sum's rounding, and h's own (a few units of what each h_i is summed from)
        rounding = (len(h) + 2) * UNIT * float(np.dot(np.abs(h), np.abs(y))
                                               + np.dot(mb.shift_magnitudes(cert.g, float(about[r])), np.abs(y) + ey))
        upper[r] = min(float(np.dot(h, y) + np.dot(np.abs(h), ey)) + rounding, 1.0)
        centred[r] = {"about": float(about[r]), "h": [float(v) for v in h], "moments": [float(v) for v in y],
                      "moment_error": [float(v) for v in ey]}
    return ConstraintCertificate(c.name, c.kind, c.bound, c.risk, list(c.steps), values, upper, err[:, 1],
                                 err[:, 2], reasons, E[:, 1], E[:, 2], c.order, certificates, err, centred)


def _usable_moments(moments: np.ndarray, errors: np.ndarray) -> int | None:
    """How many of E[q^0..q^order] to use: the most (an odd count, down to E[q^2]) whose Hankel
    matrix of normalized moments is positive definite by more than the norm of their errors.
    A nearly deterministic q makes the high-order Hankel matrix nearly singular; fewer moments
    of it are still moments, and their bound still holds. None if not even two will do."""
    from riskplan.bounds import moments as mb

    if moments[2] <= 0:
        return None
    for count in range(len(moments), 2, -2):
        mu, s = mb.normalized(moments[:count])
        spread = np.linalg.norm(mb.hankel(errors[:count] / s ** np.arange(count)))
        if mb.smallest_hankel_eigenvalue(mu) > spread:
            return count
    return None


def worst_case_bound(mean: np.ndarray, second: np.ndarray, mean_err: np.ndarray, second_err: np.ndarray,
                     bound: str) -> tuple[np.ndarray, dict[int, str]]:
    """The bound at the worst corner of the error box, and why it is 1 where it is."""
    upper = np.ones(len(mean))
    reasons: dict[int, str] = {}
    for r, (mu, s, emu, es) in enumerate(zip(mean, second, mean_err, second_err)):
        if not all(np.isfinite(v) for v in (mu, s, emu, es)):
            reasons[r] = "moments are not finite"
        elif s + es <= 0:
            reasons[r] = f"E[q^2] = {s:.6g} is not positive: not the moments of any distribution"
        elif s + es < (abs(mu) - emu) ** 2:
            reasons[r] = (f"E[q^2] = {s:.6g} < E[q]^2 = {mu * mu:.6g}: not the moments of any distribution "
                          "(a negative variance beyond rounding)")
        elif mu - emu <= 0:
            reasons[r] = "E[q] <= 0 within its error: the bound certifies nothing"
        else:
            upper[r] = float(bounds.risk_bound(mu - emu, s + es, bound))
    return upper, reasons


def _finite(value: float) -> float | None:
    value = float(value)
    return value if np.isfinite(value) else None
