"""The closure: the smallest set of monomials (the moment basis) that the dynamics map into
itself, and the transition that maps their expectations one step on."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from riskplan.compile.augment import Augmenter, _noise_atom
from riskplan.compile.model import Monomial
from riskplan.compile.poly import Poly, reduce_pythagorean, unique_exponent_rows
from riskplan.distributions.base import MOMENT_ACCURACY
from riskplan.errors import InputError, Location
from riskplan.moments import trig_moment_with_error

MAX_ORDER = 60


def grevlex(m: Monomial) -> tuple:
    return (sum(m), tuple(-e for e in m))


def downward_closure(monomials: list[Monomial], columns: list[int]) -> list[Monomial]:
    """Every monomial with the same exponents outside ``columns`` and lower or equal ones in them."""
    out: set[Monomial] = set()
    for m in set(monomials):
        ranges = [range(m[c] + 1) for c in columns]
        for powers in itertools.product(*ranges):
            mono = list(m)
            for c, e in zip(columns, powers):
                mono[c] = e
            out.add(tuple(mono))
    return sorted(out, key=grevlex)


@dataclass
class _Transition:
    """The transition's triplets: row (basis), column (basis), feature (known inputs), coefficient."""

    rows: list[np.ndarray] = field(default_factory=list)
    cols: list[np.ndarray] = field(default_factory=list)
    feats: list[np.ndarray] = field(default_factory=list)
    coefs: list[np.ndarray] = field(default_factory=list)
    mags: list[np.ndarray] = field(default_factory=list)   # sum of |contributions| of each coefficient
    errs: list[np.ndarray] = field(default_factory=list)   # sum of the error bounds of its noise moments' parts

    def as_arrays(self) -> dict[str, np.ndarray]:
        def joined(parts: list[np.ndarray], dtype) -> np.ndarray:
            return np.concatenate(parts) if parts else np.zeros(0, dtype=dtype)

        return {"rows": joined(self.rows, np.int64), "cols": joined(self.cols, np.int64),
                "feats": joined(self.feats, np.int64), "coefs": joined(self.coefs, float),
                "mags": joined(self.mags, float), "errs": joined(self.errs, float)}


class Closure:
    """Finds the basis by substituting the dynamics into monomials until nothing new appears."""

    def __init__(self, aug: Augmenter, updates: dict[str, Poly], max_basis: int):
        self.aug = aug
        self.shifted_cols = [aug.aug_names.index(x) for x in aug.shifted]
        self.space = aug.space
        self.n_aug = len(aug.aug_names)
        self.n_known = len(aug.known_names)
        self.updates = [updates[name] for name in aug.aug_names]
        self.memo: dict[Monomial, Poly] = {(0,) * self.n_aug: Poly.constant(self.space, 1.0)}
        self.max_basis = max_basis
        self.noise_cols = list(range(self.n_aug + self.n_known, self.n_aug + self.n_known + len(aug.noise_names)))
        self.noise_groups = self._noise_groups()
        self.noise_cache: dict[Monomial, tuple[float, float]] = {}
        #: the largest relative accuracy stated for a noise moment used (see Distribution.moment_accuracy)
        self.moment_accuracy = MOMENT_ACCURACY
        self.basis: list[Monomial] = []
        self.index: dict[Monomial, int] = {}
        self.queue: list[Monomial] = []
        self.features: dict[Monomial, int] = {(0,) * self.n_known: 0}

    def _noise_groups(self):
        groups = []
        names = self.aug.noise_names
        offset = self.n_aug + self.n_known
        for w, dist in self.aug.problem.noise.items():
            trig = [(f, offset + names.index(_noise_atom("cos", w, f)), offset + names.index(_noise_atom("sin", w, f)))
                    for f in self.aug.atoms.noise_freqs[w]]
            groups.append((dist, {"power": offset + names.index(w), "trig": trig}))
        return groups

    def product(self, alpha: Monomial) -> Poly:
        """The monomial ``alpha`` of the next step's state, as a polynomial of this step's."""
        return self._power(alpha, self.updates, self.memo)

    def _power(self, alpha: Monomial, factors: list[Poly], memo: dict[Monomial, Poly]) -> Poly:
        """prod_i factors[i]^alpha_i, built from the memoized product one power lower."""
        if alpha in memo:
            return memo[alpha]
        i = max(j for j, e in enumerate(alpha) if e)
        prev = list(alpha)
        prev[i] -= 1
        poly = reduce_pythagorean(self._power(tuple(prev), factors, memo) * factors[i], self.aug.pairs)
        memo[alpha] = poly
        return poly

    def expect_noise(self, poly: Poly) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(exponents without the noise, coefficients, their sums of |contributions|, the
        bounds on the error their noise moments carry)."""
        exps = poly.exponents()
        coefs, mags = poly.coefs.copy(), poly.mags.copy()
        errs = np.zeros(len(coefs))
        if self.noise_cols:
            patterns, inverse = unique_exponent_rows(exps[:, self.noise_cols])
            moments = np.array([self._noise_value(tuple(int(v) for v in row), row) for row in patterns]).reshape(-1, 2)
            values, errors = moments[inverse, 0], moments[inverse, 1]
            # the noise moments' error bounds (the coefficient's own rounding is in mags)
            errs = np.abs(coefs) * errors
            coefs = coefs * values
            mags = mags * np.abs(values)
        return exps[:, : self.n_aug + self.n_known], coefs, mags, errs

    def _noise_value(self, key: Monomial, row: np.ndarray) -> tuple[float, float]:
        """E over the noise of the monomial ``row`` (independent noises: a product of 1-D
        moments) and a bound on its absolute error (:func:`trig_moment_with_error`)."""
        if key in self.noise_cache:
            return self.noise_cache[key]
        value, upper = 1.0, 1.0   # the product of the moments and of (|moment| + its error)
        base = self.n_aug + self.n_known
        for dist, cols in self.noise_groups:
            power = int(row[cols["power"] - base])
            trig = [(f, int(row[c - base]), int(row[s - base])) for f, c, s in cols["trig"]]
            trigonometric = any(a or b for _, a, b in trig)
            if power == 0 and not trigonometric:
                continue
            moment, error = trig_moment_with_error(dist, power, trig)
            value *= moment
            upper *= abs(moment) + error
            self.moment_accuracy = max(self.moment_accuracy, dist.moment_accuracy(power, trigonometric))
        self.noise_cache[key] = (value, upper - abs(value))
        return self.noise_cache[key]

    def add(self, m: Monomial) -> None:
        """Adds ``m`` to the basis, with every lower power of the shifted states, so that
        re-centring (a binomial map) stays within the basis."""
        pending = [m]
        while pending:
            mono = pending.pop()
            if mono in self.index:
                continue
            self.index[mono] = len(self.basis)
            self.basis.append(mono)
            self.queue.append(mono)
            for c in self.shifted_cols:
                if mono[c]:
                    lower = list(mono)
                    lower[c] -= 1
                    pending.append(tuple(lower))

    def run(self, seeds: list[Monomial]) -> tuple[list[Monomial], dict[Monomial, int], dict[str, np.ndarray]]:
        increments = self._additive_increments()
        if increments is not None:
            return self._run_additive(seeds, increments)
        for m in sorted(set(seeds), key=grevlex):
            self.add(m)
        if len(self.basis) > self.max_basis:  # before expanding any of them (high powers cost the most)
            raise self._no_closure()
        transition = _Transition()
        position = 0
        while position < len(self.queue):
            alpha = self.queue[position]
            position += 1
            self._expand(alpha, transition)
        return self.basis, self.features, transition.as_arrays()

    # -- additive dynamics: x' = x + d, d free of the state -----------------------------------

    def _additive_increments(self) -> list[Poly] | None:
        """The increments d_i when every augmented variable moves as x_i + d_i with d_i
        independent of the state (noise and known inputs only), else None."""
        out = []
        for i, update in enumerate(self.updates):
            exps = update.exponents()
            state = exps[:, : self.n_aug]
            own = np.all(state == np.eye(self.n_aug, dtype=np.int64)[i], axis=1)
            if own.sum() != 1 or np.any(state[~own]):
                return None
            j = int(np.flatnonzero(own)[0])
            if np.any(exps[j, self.n_aug:]) or update.coefs[j] != 1.0:
                return None
            rest = ~own
            out.append(Poly(self.space, update.keys[rest], update.coefs[rest], update.mags[rest], update.degree,
                            canonical=True))
        return out

    def _run_additive(self, seeds: list[Monomial], increments: list[Poly]):
        """E[(x + d)^alpha] = sum over beta <= alpha of C(alpha, beta) E[x^beta] E[d^(alpha - beta)]:
        the basis is the downward closure of the seeds, and each E[d^gamma] (a polynomial in the
        known inputs) is computed once for every row it enters, instead of expanding
        (x + d)^alpha in full for each alpha (measured, the same moments to 1e-12: aerial at
        order 4, 129 moments, 8.1 s -> 2.2 s; underwater_feasible at order 4, 231 moments,
        24.7 s -> 1.5 s)."""
        basis = downward_closure(list(seeds), list(range(self.n_aug)))
        if len(basis) > self.max_basis or max(sum(m) for m in basis) > MAX_ORDER:
            self.basis = basis
            raise self._no_closure()
        for m in basis:
            self.add(m)
        self.increments = increments
        self.increment_memo: dict[Monomial, Poly] = {(0,) * self.n_aug: Poly.constant(self.space, 1.0)}
        moments: dict[Monomial, tuple[np.ndarray, ...]] = {}
        transition = _Transition()
        for alpha in self.basis:
            cols, feats, coefs, mags, errs = [], [], [], [], []
            for beta in itertools.product(*[range(e + 1) for e in alpha]):
                gamma = tuple(a - b for a, b in zip(alpha, beta))
                if gamma not in moments:
                    moments[gamma] = self._increment_moment(gamma)
                features, values, sizes, errors = moments[gamma]
                if not len(values):
                    continue
                weight = float(np.prod([math.comb(a, b) for a, b in zip(alpha, beta)]))
                cols.append(np.full(len(values), self.index[beta], dtype=np.int64))
                feats.append(features)
                coefs.append(weight * values)
                mags.append(weight * sizes)
                errs.append(weight * errors)
            if coefs:
                transition.rows.append(np.full(sum(len(c) for c in coefs), self.index[alpha], dtype=np.int64))
                transition.cols.append(np.concatenate(cols))
                transition.feats.append(np.concatenate(feats))
                transition.coefs.append(np.concatenate(coefs))
                transition.mags.append(np.concatenate(mags))
                transition.errs.append(np.concatenate(errs))
        return self.basis, self.features, transition.as_arrays()

    def _increment_moment(self, gamma: Monomial) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """E over the noise of d^gamma: (feature indices, coefficients, their |contributions|,
        their noise moments' error bounds)."""
        try:
            poly = self._power(gamma, self.increments, self.increment_memo)
        except OverflowError:
            raise self._no_closure() from None
        exps, values, mags, errs = self.expect_noise(poly)
        known = exps[:, self.n_aug:]
        unique, inverse = unique_exponent_rows(known)
        values = np.bincount(inverse, weights=values, minlength=len(unique))
        mags = np.bincount(inverse, weights=mags, minlength=len(unique))
        errs = np.bincount(inverse, weights=errs, minlength=len(unique))
        keep = np.abs(values) > 0
        features = np.array([self.features.setdefault(tuple(int(e) for e in row), len(self.features))
                             for row in unique[keep]], dtype=np.int64)
        return features, values[keep], mags[keep], errs[keep]

    def _expand(self, alpha: Monomial, transition: _Transition) -> None:
        """One row of the transition: E[alpha(next state)] in this step's moments and known inputs."""
        try:
            poly = self.product(alpha)
        except OverflowError:
            raise self._no_closure() from None
        exps, values, mags, errs = self.expect_noise(poly)
        # terms that differed only in their noise factors now coincide: add them up
        combined, inverse = unique_exponent_rows(exps)
        values = np.bincount(inverse, weights=values, minlength=len(combined))
        mags = np.bincount(inverse, weights=mags, minlength=len(combined))
        errs = np.bincount(inverse, weights=errs, minlength=len(combined))
        keep = np.abs(values) > 0
        combined, values, mags, errs = combined[keep], values[keep], mags[keep], errs[keep]
        states_u, states_inv = unique_exponent_rows(combined[:, : self.n_aug])
        known_u, known_inv = unique_exponent_rows(combined[:, self.n_aug:])
        state_index = np.empty(len(states_u), dtype=np.int64)
        for r, row in enumerate(states_u):
            sm = tuple(int(e) for e in row)
            self.add(sm)
            if len(self.basis) > self.max_basis or sum(sm) > MAX_ORDER:
                raise self._no_closure()
            state_index[r] = self.index[sm]
        feature_index = np.array([self.features.setdefault(tuple(int(e) for e in row), len(self.features))
                                  for row in known_u], dtype=np.int64)
        transition.rows.append(np.full(len(values), self.index[alpha], dtype=np.int64))
        transition.cols.append(state_index[states_inv.ravel()])
        transition.feats.append(feature_index[known_inv.ravel()])
        transition.coefs.append(values)
        transition.mags.append(mags)
        transition.errs.append(errs)

    def _no_closure(self) -> InputError:
        arr = np.array(self.basis)
        growth = arr.max(axis=0)
        worst = int(np.argmax(growth))
        name = self.aug.aug_names[worst]
        state = name[4:-1] if name.startswith(("cos(", "sin(")) else name
        source = self.aug.problem.dynamics.get(state)
        return InputError(
            f"the moment basis does not close (past {len(self.basis)} moments or order {MAX_ORDER}; powers "
            f"of '{name}' reached {int(growth[worst])}): substituting the dynamics of '{state}' keeps "
            "adding monomials",
            source.location if source else Location(self.aug.problem.file),
            "the dynamics must not raise the degree: give the states weights so that no update "
            "raises the weighted degree (for example x+ = x + dt*v*cos(theta)); x+ = x*cos(theta) "
            "or x+ = x + dt*x**2 never close",
        )
