"""The compiled moment system: plain data, testable without IPOPT.

Every state that is not an angle is carried as its deviation from a reference trajectory
r (see :mod:`riskplan.compile.centre`). For a basis B of monomials of the augmented state,
the moments m(k) = E[B(x_aug(k) - r_k)] obey

    m(k+1)[i] = sum over entries (i, j, f, c) of  c * F_f(u_k, p_k) * m(k)[j]

where F_f are monomials of the known atoms (controls, t, cos/sin of control expressions,
and the reference's per-step numbers p_k = (t_k, r_k, r_k - r_{k+1})). Noise expectations
are already numbers in c. Each chance constraint gives, at each of its steps, two vectors
a, b with E[q] = a . m and E[q^2] = b . m.

This module has no sympy: a compiled system loads from the cache without it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from riskplan.compile.groups import SharedPolynomials, shared_of

Monomial = tuple[int, ...]

#: the moments bound with ``order: auto`` takes the highest order (8, 6, 4) whose closure
#: carries at most this many moments (a count, not a time: the plan never depends on the machine)
MOMENT_BUDGET = 250
#: ... or this many where the controls move only the means (riskplan.compile.spread): there the
#: NLP works on the few moments its rows read (riskplan.nlp.means), and compiling is the cost
FIXED_SPREAD_BUDGET = 500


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
    tree: Any = None     # the expression of p, evaluated at the reference when rows are bound
    sign: float = 1.0    # q = sign * p
    mean_mag: np.ndarray | None = None    # rounding-error bounds of the row coefficients
    second_mag: np.ndarray | None = None
    order: int = 2       # the moments of q the bound uses: E[q^j], j <= order
    powers: np.ndarray | None = None      # order > 2: (len(steps), order + 1, n), E[q^j] = powers[r, j] . m
    powers_mag: np.ndarray | None = None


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
    transition: dict[str, np.ndarray]       # rows, cols, feats, coefs (the compiler's; see __getstate__)
    m0: np.ndarray
    constraints: list[ConstraintRows]
    stage_cost: dict[str, np.ndarray]       # cols, feats, coefs
    terminal_cost: np.ndarray
    report: dict[str, tuple[int, int]]      # state -> (index of E[s], index of E[s^2])
    nominal: dict[str, Any] = field(default_factory=dict)  # deterministic twin, for warm starts
    timings: dict[str, float] = field(default_factory=dict)
    shifted: list[str] = field(default_factory=list)        # states carried as x - r_k
    known_inputs: list[str] = field(default_factory=lambda: ["t"])  # names of p_k's entries
    parameters: dict[str, Any] = field(default_factory=dict)        # name -> Distribution
    initial: dict[str, Any] = field(default_factory=dict)           # state -> Distribution
    terminal_tree: Any = None
    reference: np.ndarray | None = None   # (T+1, n_states): r_k (0 for angle states)
    knowns: np.ndarray | None = None      # (T+1, len(known_inputs)): p_k
    #: the re-centring map S_k of every step: fixed sparsity, values per step (T, nnz)
    shift_pattern: dict[str, np.ndarray] = field(default_factory=dict)
    shifts: np.ndarray | None = None
    #: relative accuracy of the noise moments in the transition coefficients
    moment_accuracy: float = 1e-14
    mission_risk: float | None = None     # the obstacles' per-step bounds must sum to at most this
    #: the controls move only the means: the central moments are the same for every control
    #: sequence (see riskplan.compile.spread)
    fixed_spread: bool = False
    #: what the compiler chose for the user and why (order auto below an infinite moment)
    notes: list[str] = field(default_factory=list)
    #: built CasADi functions, shared by every re-centred copy (they do not depend on r)
    functions: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)
    #: the transition grouped by shared polynomials, made when compiled (see :meth:`shared`)
    groups: SharedPolynomials | None = field(default=None, repr=False, compare=False)

    def __getstate__(self) -> dict[str, Any]:
        """Pickled (the compile cache) without the built functions, and without the
        transition's triplets where it has its groups, from which everything after the
        compiler works: underwater_feasible at order 8 has 25 million triplets, a 1 GB file
        that took 1.9 s to load; its groups take a few MB."""
        state = dict(self.__dict__)
        state["functions"] = {}
        if self.groups is not None:
            state["transition"] = {"terms": np.array(self.transition_terms)}
        return state

    @property
    def transition_terms(self) -> int:
        """How many (row, column, feature) terms the compiled transition has."""
        tr = self.transition
        return int(tr["terms"]) if "terms" in tr else len(tr["coefs"])

    @property
    def size(self) -> int:
        return len(self.basis)

    @property
    def in_means(self) -> bool:
        """The controls move only the means and every state is shifted (no angle): the NLP can
        be written in the means (riskplan.nlp.means)."""
        return self.fixed_spread and not self.angle_states and len(self.shifted) == len(self.states)

    def index(self, monomial: Monomial) -> int:
        return self.basis_index[tuple(monomial)]

    @property
    def basis_index(self) -> dict[Monomial, int]:
        if "basis_index" not in self.functions:
            self.functions["basis_index"] = {m: i for i, m in enumerate(self.basis)}
        return self.functions["basis_index"]

    def monomial_name(self, i: int) -> str:
        parts = []
        for name, e in zip(self.aug_vars, self.basis[i]):
            if e:
                parts.append(name if e == 1 else f"{name}^{e}")
        return "*".join(parts) or "1"

    # -- numeric evaluation (tests, warm starts, reports) ---------------------------------
    def step_inputs(self, k: int) -> np.ndarray:
        """p_k: t_k and the reference's numbers at step k."""
        if self.knowns is None:
            out = np.zeros(len(self.known_inputs))
            out[0] = k * self.dt
            return out
        return self.knowns[k]

    def input_matrix(self) -> np.ndarray:
        """p_k for k = 0..T-1 as columns."""
        return np.column_stack([self.step_inputs(k) for k in range(self.steps)])

    def guess_controls(self) -> np.ndarray:
        """From each control's ``guess``; else the middle of its bounds, else 0 clipped to them."""
        columns = []
        for c in self.controls:
            g = c["guess"]
            if g is None:
                lo, hi = c["low"], c["high"]
                if lo is not None and hi is not None:
                    g = 0.5 * (lo + hi)
                else:
                    g = float(np.clip(0.0, -np.inf if lo is None else lo, np.inf if hi is None else hi))
            columns.append(np.broadcast_to(np.asarray(g, dtype=float), (self.steps,)).copy())
        return np.column_stack(columns) if columns else np.zeros((self.steps, 0))

    def feature_values(self, u: np.ndarray, k: int, dtype: Any = float) -> np.ndarray:
        from riskplan.spec.expressions import evaluate

        env = {c["name"]: dtype(v) for c, v in zip(self.controls, u)}
        env.update((name, dtype(v)) for name, v in zip(self.known_inputs, self.step_inputs(k).tolist()))
        if len(self.atoms) == 0:
            return np.ones(len(self.features), dtype=dtype)
        atoms = np.array([dtype(evaluate(a, env, np.sin, np.cos)) for a in self.atoms], dtype=dtype)
        made = self.functions.get("feature_exponents")
        if made is None or made[0] is not self.features:   # made once per feature list
            made = self.functions["feature_exponents"] = (self.features, np.array(
                self.features, dtype=np.int64).reshape(len(self.features), len(self.atoms)))
        exps = made[1]
        return np.prod(np.where(exps > 0, atoms[None, :] ** exps, dtype(1)), axis=1)

    def transition_matrix(self, u: np.ndarray, k: int) -> np.ndarray:
        """The whole step map S_k A(u_k, p_k) as a dense matrix."""
        A = self.compiled_step(u, k)
        return np.column_stack([self.shift(k, A[:, j]) for j in range(self.size)])

    def shared(self) -> SharedPolynomials:
        """The transition grouped by shared polynomials (riskplan.compile.groups)."""
        return shared_of(self)

    def step_entries(self, u: np.ndarray, k: int, dtype: Any = float) -> np.ndarray:
        """A(u_k, p_k)'s non-zeros, in the order of :meth:`shared`'s entries."""
        return self.shared().entries(self.feature_values(u, k, dtype))

    def compiled_step(self, u: np.ndarray, k: int) -> np.ndarray:
        """A(u_k, p_k): moments of d_k + g about r_k (before re-centring), dense."""
        groups = self.shared()
        n = self.size
        A = np.zeros(n * n)
        A[groups.entry_rows * n + groups.entry_cols] = self.step_entries(u, k)
        return A.reshape(n, n)

    def shift(self, k: int, moments: np.ndarray) -> np.ndarray:
        """S_k applied to moments about r_k: the same moments about r_{k+1}."""
        if self.shifts is None:
            return moments
        p = self.shift_pattern
        return np.bincount(p["rows"], weights=self.shifts[k] * moments[p["cols"]], minlength=self.size)

    def control_periods(self) -> dict[int, float]:
        """Controls on which the moment dynamics depend only through sin/cos of one affine
        k*u + c: shifting such a control by 2*pi/|k| leaves every moment unchanged (the cost
        may change). Returns {control index: period}."""
        from riskplan.spec.expressions import evaluate, symbols

        used = set(self.shared().poly_feats.tolist())  # (np.unique would import numpy.ma)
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
        groups = self.shared()
        for k in range(self.steps):
            moved = np.bincount(groups.entry_rows, weights=self.step_entries(controls[k], k) * m[k][groups.entry_cols],
                                minlength=self.size)
            m[k + 1] = self.shift(k, moved)
        return m

    def state_statistics(self, moments: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and standard deviation of every original state at k = 0..T from the moments."""
        means, stds = [], []
        for j, s in enumerate(self.states):
            i1, i2 = self.report[s]
            deviation = moments[:, i1]
            offset = self.reference[:, j] if self.reference is not None else 0.0
            means.append(offset + deviation)
            stds.append(np.sqrt(np.maximum(moments[:, i2] - deviation**2, 0.0)))
        return np.column_stack(means), np.column_stack(stds)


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
