"""Centred coordinates: the moment system about a reference trajectory.

Raw moments lose every digit when a state's mean is large against its spread: in a map
frame (x near 30000, spread 0.1) E[x^2] is 9e8 and the variance hides in its last bits.
The compiler therefore carries every state x that is not an angle as its deviation
d = x - r_k from a reference trajectory r (the deterministic twin of a control sequence),
and the moment system is that of d. The compiled data holds r only as a per-step input
(``ref:x`` = r_k, where the dynamics are not translation invariant); :func:`bind` fills
it in and computes what depends on r's values:

- the initial moments E[(x_0 - r_0)^a] from central moments of the initial distributions;
- every chance-constraint row: q is evaluated from its expression tree with polynomial
  arithmetic at x = r_k + d and at each parameter P = E[P] + e, so that numbers such as
  r_k - 30000 are formed before anything is expanded, and the expectation over e uses the
  parameters' central moments;
- the terminal cost likewise;
- the re-centring from step to step: the compiled update gives the moments of
  d_k + g about r_k, and the binomial map S_k (shift by r_k - r_{k+1}) moves them to
  r_{k+1}, so m(k+1) = S_k A(u_k, p_k) m(k).

This module has no sympy: warm runs bind from the cache without it.
"""

from __future__ import annotations

import dataclasses
import itertools
from math import comb, prod
from typing import Any

import numpy as np

from riskplan.compile.poly import BatchPoly, Space
from riskplan.compile.powers import expected_powers, integrated
from riskplan.moments import trig_moment_with_error
from riskplan.spec.expressions import evaluate


def nominal_trajectory(system: Any, controls: np.ndarray) -> np.ndarray:
    """States of the deterministic twin (noise at its mean, x_0 at its mean) at k = 0..T,
    shape (T+1, n_states)."""
    nominal = system.nominal
    controls = np.asarray(controls, dtype=float).reshape(system.steps, -1)
    names = [c["name"] for c in system.controls]
    state = {s: float(v) for s, v in nominal["initial"].items()}
    out = np.empty((system.steps + 1, len(system.states)))
    out[0] = [state[s] for s in system.states]
    with np.errstate(all="ignore"):
        for k in range(system.steps):
            env = {"t": k * system.dt, "k": float(k), "dt": system.dt, **nominal["noise"], **state}
            env.update(zip(names, controls[k].tolist()))
            state = {s: float(evaluate(tree, env, np.sin, np.cos)) for s, tree in nominal["dynamics"].items()}
            out[k + 1] = [state[s] for s in system.states]
    return out


def recentred(system: Any, controls: np.ndarray) -> Any:
    """``system`` about the deterministic twin of ``controls`` (about 0 where the twin
    overflows: the moments then overflow too, and the planner says so)."""
    reference = nominal_trajectory(system, controls)
    return bind(system, np.where(np.isfinite(reference), reference, 0.0))


def bind(system: Any, reference: np.ndarray) -> Any:
    """A copy of ``system`` whose reference trajectory is ``reference`` (T+1, n_states)."""
    reference = np.array(reference, dtype=float).reshape(system.steps + 1, len(system.states))
    for j, s in enumerate(system.states):
        if s not in system.shifted:
            reference[:, j] = 0.0
    columns = [system.states.index(s) for s in system.shifted]
    r = reference[:, columns]
    times = np.arange(system.steps + 1)[:, None] * system.dt
    knowns = np.hstack([times, r])
    pattern = system.shift_pattern
    steps = r[:-1] - r[1:]  # (T, n_shifted)
    shifts = None
    if len(columns) and np.any(steps):
        with np.errstate(over="ignore", invalid="ignore"):
            # each power of each step once, then gathered (elementwise float ** int over the
            # pattern's 135,751 rows took 0.07-0.3 s a binding at underwater_feasible's order 8)
            exps = pattern["exps"]
            table = steps[:, :, None] ** np.arange(int(exps.max(initial=0)) + 1)   # (T, n_shifted, powers)
            gathered = np.ones((len(steps), len(exps)))
            for j in range(len(columns)):
                gathered *= table[:, j, exps[:, j]]
            shifts = pattern["coefs"][None, :] * gathered
    evaluator = _Evaluator(system, reference)
    constraints = [
        dataclasses.replace(c, mean=rows[0], second=rows[1], mean_mag=rows[2], second_mag=rows[3],
                            powers=rows[4], powers_mag=rows[5])
        for c, rows in ((c, evaluator.constraint_rows(c)) for c in system.constraints)
    ]
    terminal = (evaluator.row(system.terminal_tree, system.steps, 1.0)[0]
                if system.terminal_tree is not None else np.zeros(system.size))
    return dataclasses.replace(
        system, reference=reference, knowns=knowns, shifts=shifts, m0=initial_moments(system, reference[0]),
        constraints=constraints, terminal_cost=terminal,
    )


def shift_pattern(basis: list[tuple[int, ...]], columns: list[int]) -> dict[str, np.ndarray]:
    """The binomial map E[(d + c)^a] = sum_b C(a, b) c^(a-b) E[d^b] on the basis, over the
    shifted ``columns``: rows a, cols b, coefficients prod C(a_i, b_i) and the exponents
    a - b of the shift c (the basis is closed under lowering those powers)."""
    index = {m: i for i, m in enumerate(basis)}
    rows, cols, coefs, exps = [], [], [], []
    for i, a in enumerate(basis):
        for lower in itertools.product(*[range(a[c] + 1) for c in columns]):
            b = list(a)
            for c, e in zip(columns, lower):
                b[c] = e
            rows.append(i)
            cols.append(index[tuple(b)])
            coefs.append(float(prod(comb(a[c], e) for c, e in zip(columns, lower))))
            exps.append([a[c] - e for c, e in zip(columns, lower)])
    return {"rows": np.array(rows, dtype=np.int64), "cols": np.array(cols, dtype=np.int64),
            "coefs": np.array(coefs), "exps": np.array(exps, dtype=np.int64).reshape(len(rows), len(columns))}


def initial_moments(system: Any, r0: np.ndarray) -> np.ndarray:
    """E[B(d_0)] for the basis B: states independent at k = 0, so products of 1-D moments."""
    basis = np.array(system.basis, dtype=np.int64).reshape(len(system.basis), len(system.aug_vars))
    m0 = np.ones(len(system.basis))
    for j, s in enumerate(system.states):
        dist = system.initial[s]
        col = system.aug_vars.index(s)
        if s in system.angle_states:
            c, si = system.aug_vars.index(f"cos({s})"), system.aug_vars.index(f"sin({s})")
            keys = {tuple(row) for row in basis[:, [col, c, si]].tolist()}
            # summed as a series where the angle's spread is small (E[sin^8] of a heading with
            # spread 0.02 is 2e-16, which a sum of exponentials gets only to within 1e-16)
            table = {key: trig_moment_with_error(dist, key[0], [(1.0, key[1], key[2])])[0] for key in keys}
            m0 *= np.array([table[tuple(row)] for row in basis[:, [col, c, si]].tolist()])
            continue
        powers = basis[:, col]
        m0 *= shifted_moments(dist, float(dist.mean) - float(r0[j]), int(powers.max()))[powers]
    return m0


def shifted_moments(dist: Any, offset: float, order: int) -> np.ndarray:
    """E[(w - E[w] + offset)^a] for a = 0..order, from central moments."""
    central = [dist.central_moment(i) for i in range(order + 1)]
    out = np.empty(order + 1)
    for a in range(order + 1):
        out[a] = sum(comb(a, i) * offset ** (a - i) * central[i] for i in range(a + 1)) if offset else central[a]
    return out


class _Evaluator:
    """Constraint and cost polynomials at the reference, as rows over the moment basis: each
    tree is evaluated once for all its steps (:class:`~riskplan.compile.poly.BatchPoly`)."""

    def __init__(self, system: Any, reference: np.ndarray):
        self.system = system
        self.reference = reference
        self.params = list(system.parameters)
        self.space = Space(tuple(system.aug_vars) + tuple(self.params))
        self.index = {m: i for i, m in enumerate(system.basis)}
        self.n_aug = len(system.aug_vars)
        self.central: dict[str, np.ndarray] = {p: np.ones(1) for p in self.params}
        self.envs: dict[tuple[int, ...], _Env] = {}

    def _central(self, p: str, order: int) -> np.ndarray:
        table = self.central[p]
        if len(table) <= order:
            dist = self.system.parameters[p]
            table = self.central[p] = np.array([dist.central_moment(i) for i in range(order + 1)])
        return table

    def _env(self, steps: list[int]) -> dict[str, Any]:
        key = tuple(steps)
        if key not in self.envs:
            self.envs[key] = _Env(self, steps)
        return self.envs[key]

    def _poly(self, tree: Any, steps: list[int], sign: float) -> BatchPoly:
        value = evaluate(tree, self._env(steps), _pointwise(np.sin), _pointwise(np.cos))
        if not isinstance(value, BatchPoly):
            value = BatchPoly.constant(self.space, np.full(len(steps), float(value)))
        return value * sign

    def _expected(self, poly: BatchPoly) -> BatchPoly:
        """E over the parameters: a polynomial in the state alone."""
        return integrated(poly, self.n_aug, lambda j, order: self._central(self.params[j], order))

    def _expected_rows(self, poly: BatchPoly) -> tuple[np.ndarray, np.ndarray]:
        """E over the parameters as rows over the basis (one per point), and a bound on the
        rounding error of each row coefficient."""
        poly = self._expected(poly)
        coefs, errors = poly.coefs, poly.errors
        errors = errors + len(coefs) * BatchPoly.UNIT * np.abs(coefs)  # the sums below
        n = len(self.system.basis)
        exps = poly.exponents()
        cols = np.array([self.index[m] for m in map(tuple, exps[:, : self.n_aug].tolist())], dtype=np.int64)
        order = np.argsort(cols, kind="stable")
        starts = np.flatnonzero(np.r_[True, np.diff(cols[order]) != 0])
        rows = np.zeros((poly.points, n))
        mags = np.zeros((poly.points, n))
        if len(cols):
            rows[:, cols[order][starts]] = np.add.reduceat(coefs[order], starts, axis=0).T
            mags[:, cols[order][starts]] = np.add.reduceat(errors[order], starts, axis=0).T
        return rows, mags

    def row(self, tree: Any, k: int, sign: float) -> tuple[np.ndarray, np.ndarray]:
        rows, mags = self._expected_rows(self._poly(tree, [k], sign))
        return rows[0], mags[0]

    def constraint_rows(self, c: Any) -> tuple[Any, ...]:
        """E[q] and E[q^2] as rows, their rounding bounds, and for the moments bound every
        E[q^j], j = 0..order, stacked (else None)."""
        q = self._poly(c.tree, list(c.steps), c.sign)
        mean, mean_mag = self._expected_rows(q)
        square = q * q
        second, second_mag = self._expected_rows(square)
        if c.order <= 2:
            return mean, second, mean_mag, second_mag, None, None
        n = len(self.system.basis)
        zero = np.zeros((len(c.steps), n))
        one = zero.copy()
        one[:, self.index[(0,) * self.n_aug]] = 1.0
        rows, mags = [one, mean, second], [zero, mean_mag, second_mag]
        for power in expected_powers(q, c.order, self._expected)[3:]:
            row, mag = self._expected_rows(power)
            rows.append(row)
            mags.append(mag)
        return mean, second, mean_mag, second_mag, np.stack(rows, axis=1), np.stack(mags, axis=1)


class _Env(dict):
    """The values of the names at a set of steps, built when a tree first asks for them:
    t, k and dt as numbers per step, a shifted state as r_k + d, a parameter as E[P] + e."""

    def __init__(self, evaluator: _Evaluator, steps: list[int]):
        super().__init__()
        self.evaluator, self.steps = evaluator, steps
        ks = np.asarray(steps, dtype=float)
        space, dt = evaluator.space, evaluator.system.dt
        self.update(t=BatchPoly.constant(space, ks * dt), k=BatchPoly.constant(space, ks), dt=dt)

    def __missing__(self, name: str) -> Any:
        ev, n = self.evaluator, len(self.steps)
        system = ev.system
        if name in system.states:
            offset = (ev.reference[self.steps, system.states.index(name)] if name in system.shifted
                      else np.zeros(n))
        elif name in system.parameters:
            offset = np.full(n, float(system.parameters[name].mean))
        else:
            raise KeyError(name)
        value = BatchPoly.variable(ev.space, name, n)
        if np.any(offset):
            value = BatchPoly(ev.space, np.vstack([np.zeros_like(value.keys), value.keys]),
                              np.vstack([offset, value.coefs]), np.zeros((2, n)), canonical=True)
        self[name] = value
        return value


def _pointwise(func):
    def apply(value: Any) -> Any:
        return value.apply(func) if isinstance(value, BatchPoly) else func(value)

    return apply
