"""The compiled moment system (DESIGN sections 3-6): plain data, testable without IPOPT.

For a basis B of monomials of the augmented state, the moments m(k) = E[B(x_aug(k))] obey

    m(k+1)[i] = sum over entries (i, j, f, c) of  c * F_f(u_k, t_k) * m(k)[j]

where F_f are monomials of the known atoms (controls, t, cos/sin of control expressions).
Noise expectations are already numbers in c. Each chance constraint gives, at each of its
steps, two vectors a, b with E[q] = a . m and E[q^2] = b . m.

This module has no sympy: a compiled system loads from the cache without it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

Monomial = tuple[int, ...]


@dataclass
class ConstraintRows:
    """A chance constraint as linear maps of the moments: q is p for an obstacle (unsafe
    where q <= 0) and -p for the goal (missed where q < 0)."""

    name: str
    kind: str
    bound: str
    risk: float
    steps: list[int]
    mean: np.ndarray     # (len(steps), n): E[q] = mean[r] . m(steps[r])
    second: np.ndarray   # (len(steps), n): E[q^2] = second[r] . m(steps[r])
    text: str = ""


@dataclass
class CompiledSystem:
    name: str
    sha256: str
    steps: int
    dt: float
    states: list[str]
    angle_states: list[str]
    aug_vars: list[str]
    basis: list[Monomial]
    controls: list[dict[str, Any]]          # name, low, high, guess
    atoms: list[Any]                        # expression trees over controls and t
    atom_names: list[str]
    features: list[Monomial]                # exponents over atoms; features[0] = ()^0 = 1
    transition: dict[str, np.ndarray]       # rows, cols, feats, coefs
    m0: np.ndarray
    constraints: list[ConstraintRows]
    stage_cost: dict[str, np.ndarray]       # cols, feats, coefs
    terminal_cost: np.ndarray
    report: dict[str, tuple[int, int]]      # state -> (index of E[s], index of E[s^2])
    nominal: dict[str, Any] = field(default_factory=dict)  # deterministic twin, for warm starts
    timings: dict[str, float] = field(default_factory=dict)

    @property
    def size(self) -> int:
        return len(self.basis)

    def index(self, monomial: Monomial) -> int:
        return self.basis.index(tuple(monomial))

    def monomial_name(self, i: int) -> str:
        parts = []
        for name, e in zip(self.aug_vars, self.basis[i]):
            if e:
                parts.append(name if e == 1 else f"{name}^{e}")
        return "*".join(parts) or "1"

    # -- numeric evaluation (tests, warm starts, reports) ---------------------------------
    def feature_values(self, u: np.ndarray, t: float) -> np.ndarray:
        from riskplan.spec.expressions import evaluate

        env = {c["name"]: float(v) for c, v in zip(self.controls, u)}
        env["t"] = t
        atoms = np.array([float(evaluate(a, env, np.sin, np.cos)) for a in self.atoms])
        exps = np.array(self.features, dtype=float).reshape(len(self.features), len(self.atoms))
        if len(self.atoms) == 0:
            return np.ones(len(self.features))
        return np.prod(np.where(exps > 0, atoms[None, :] ** exps, 1.0), axis=1)

    def transition_matrix(self, u: np.ndarray, t: float) -> np.ndarray:
        F = self.feature_values(u, t)
        n = self.size
        tr = self.transition
        return np.bincount(tr["rows"] * n + tr["cols"], weights=tr["coefs"] * F[tr["feats"]], minlength=n * n).reshape(n, n)

    def control_periods(self) -> dict[int, float]:
        """Controls on which the moment dynamics depend only through sin/cos of one affine
        k*u + c: shifting such a control by 2*pi/|k| leaves every moment unchanged (the cost
        may change). Returns {control index: period}."""
        from riskplan.spec.expressions import evaluate, symbols

        used = set(self.transition["feats"].tolist())  # (np.unique would import numpy.ma)
        periods: dict[int, float] = {}
        for i, c in enumerate(self.controls):
            name, slope, periodic = c["name"], None, True
            for j, atom in enumerate(self.atoms):
                if name not in symbols(atom) or not any(self.features[f][j] for f in used):
                    continue
                k = _trig_slope(atom, name, evaluate)
                if k is None or (slope is not None and not np.isclose(k, slope)):
                    periodic = False
                    break
                slope = k
            if periodic and slope:
                periods[i] = 2.0 * np.pi / abs(slope)
        return periods

    def propagate(self, controls: np.ndarray) -> np.ndarray:
        """Moments m(k), k = 0..T, for a control array of shape (T, n_controls)."""
        controls = np.asarray(controls, dtype=float).reshape(self.steps, -1)
        m = np.empty((self.steps + 1, self.size))
        m[0] = self.m0
        for k in range(self.steps):
            m[k + 1] = self.transition_matrix(controls[k], k * self.dt) @ m[k]
        return m


def _trig_slope(atom, name: str, evaluate) -> float | None:
    """k if ``atom`` is sin or cos of k*name + c (name its only symbol), else None."""
    if atom[0] != "call" or atom[1] not in ("sin", "cos"):
        return None
    arg = atom[2]
    try:
        a0, a1, a2 = (float(evaluate(arg, {name: x})) for x in (0.0, 1.0, 2.0))
    except KeyError:
        return None  # another symbol (t, a second control) in the argument
    k = a1 - a0
    return k if k != 0 and np.isclose(a2 - a0, 2 * k) else None


@dataclass
class ParameterMoments:
    """E_w[q], E_w[q^2] of one constraint for a deterministic state, as polynomials in the
    states (exponents over ``states``), at time ``t``; and q itself by powers of its single
    parameter when it has one (for exact true risks)."""

    states: list[str]
    mean: tuple[np.ndarray, np.ndarray]     # (exponents, coefficients)
    second: tuple[np.ndarray, np.ndarray]
    by_parameter: dict[int, tuple[np.ndarray, np.ndarray]] | None
    parameter: str | None

    @staticmethod
    def evaluate(terms: tuple[np.ndarray, np.ndarray], grids: dict[str, np.ndarray], states: list[str]):
        exps, coefs = terms
        shape = np.shape(next(iter(grids.values())))
        total = np.zeros(shape)
        for row, c in zip(exps, coefs):
            term = np.full(shape, float(c))
            for name, e in zip(states, row):
                if e:
                    term = term * np.asarray(grids[name]) ** int(e)
            total = total + term
        return total
