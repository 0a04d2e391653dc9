"""The angle frame of central moments: for an angle state theta and a frame angle phi, the
moments in (theta - phi, 1 - cos(theta - phi), sin(theta - phi)) from those in (theta,
cos theta, sin theta), and back.

Raw moments of cos theta and sin theta are of size 1, and the spread of the states they
move hides in cancellations such as E[cos^2] - E[cos]^2 (measured on unicycle_ellipse: the
defect Jacobian of central moments in x and y kept a condition of 2.8e9). About the angle's
own mean the versine 1 - cos(theta - phi) is of the size of the angle's variance and the sine
of its spread, so their moments, scaled by their size, measure what moves. Both maps are
linear in the moments, with coefficients polynomial in phi, cos phi and sin phi; the basis
keeps sin to the power 0 or 1 (sin^2 = 1 - cos^2), and in the frame the same identity reads
s'^2 = 2 v' - v'^2, so the frame's basis is the compiled one with its atoms renamed.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from riskplan.compile.model import CompiledSystem
from riskplan.nlp.steps import ccs_sparsity

Local = tuple[int, int, int]    # exponents of (angle, cos atom, sin atom) or (angle', versine, sine)
Poly = dict[Local, Any]         # local exponents -> SX coefficient


class NotClosed(ValueError):
    """The basis is not closed under the frame change (an image monomial is not in it)."""


def _multiply(a: Poly, b: Poly) -> Poly:
    out: Poly = {}
    for ka, ca_ in a.items():
        for kb, cb in b.items():
            key = (ka[0] + kb[0], ka[1] + kb[1], ka[2] + kb[2])
            out[key] = out.get(key, 0) + ca_ * cb
    return out


def _reduce(poly: Poly, into_frame: bool) -> Poly:
    """sin to the power 0 or 1: s^2 = 1 - c^2 in raw atoms, s'^2 = 2 v' - v'^2 in the frame."""
    out: Poly = {}
    todo = list(poly.items())
    while todo:
        (e, p, q), coef = todo.pop()
        if q < 2:
            out[(e, p, q)] = out.get((e, p, q), 0) + coef
            continue
        if into_frame:
            todo += [((e, p + 1, q - 2), 2 * coef), ((e, p + 2, q - 2), -coef)]
        else:
            todo += [((e, p, q - 2), coef), ((e, p + 2, q - 2), -coef)]
    return out


def _power(poly: Poly, n: int, into_frame: bool) -> Poly:
    out: Poly = {(0, 0, 0): 1}
    for _ in range(n):
        out = _reduce(_multiply(out, poly), into_frame)
    return out


def _substitution(phi: Any, into_frame: bool) -> tuple[Poly, Poly, Poly]:
    """The old atoms in the new ones (``into_frame`` False: raw from frame) or the frame's
    atoms in the raw ones (True), each a polynomial of the other three."""
    c, s = ca.cos(phi), ca.sin(phi)
    if into_frame:   # theta' = theta - phi, v' = 1 - c cos - s sin, s' = -s cos + c sin
        return ({(1, 0, 0): 1, (0, 0, 0): -phi}, {(0, 0, 0): 1, (0, 1, 0): -c, (0, 0, 1): -s},
                {(0, 1, 0): -s, (0, 0, 1): c})
    # theta = theta' + phi, cos = c (1 - v') - s s', sin = s (1 - v') + c s'
    return ({(1, 0, 0): 1, (0, 0, 0): phi}, {(0, 0, 0): c, (0, 1, 0): -c, (0, 0, 1): -s},
            {(0, 0, 0): s, (0, 1, 0): -s, (0, 0, 1): c})


def _matrix(system: CompiledSystem, columns: list[int], phi: Any, into_frame: bool) -> Any:
    """The n x n map of one angle: row a holds monomial a of the target coordinates in the
    source coordinates' basis. Raises NotClosed where an image falls outside the basis."""
    index = system.basis_index
    subs = _substitution(phi, into_frame)
    cache: dict[Local, Poly] = {}
    rows, cols, values = [], [], []
    for i, a in enumerate(system.basis):
        local: Local = (a[columns[0]], a[columns[1]], a[columns[2]])
        if local not in cache:
            poly: Poly = {(0, 0, 0): 1}
            for sub, n in zip(subs, local):
                poly = _reduce(_multiply(poly, _power(sub, n, not into_frame)), not into_frame)
            cache[local] = poly
        for key, coef in cache[local].items():
            b = list(a)
            for c, e in zip(columns, key):
                b[c] = e
            j = index.get(tuple(b))
            if j is None:
                raise NotClosed(system.monomial_name(i))
            rows.append(i)
            cols.append(j)
            values.append(coef)
    order = np.lexsort((np.array(rows), np.array(cols)))
    entries = ca.vertcat(*[ca.SX(values[k]) for k in order.tolist()])
    n = system.size
    return ca.SX(ccs_sparsity(np.array(rows)[order], np.array(cols)[order], (n, n)), entries)


def angle_columns(system: CompiledSystem) -> list[list[int]]:
    """Per angle state, the augmented columns of (theta, cos theta, sin theta)."""
    return [[system.aug_vars.index(t), system.aug_vars.index(f"cos({t})"), system.aug_vars.index(f"sin({t})")]
            for t in system.angle_states]


class Rotation:
    """``into_frame(phi)`` maps raw moments to the frame's at angles phi (one per angle
    state), ``from_frame(phi)`` back; both SX functions of phi."""

    def __init__(self, system: CompiledSystem):
        phi = ca.SX.sym("phi", len(system.angle_states))
        n = system.size
        maps = {}
        for into in (True, False):
            M = ca.SX.eye(n)
            for j, columns in enumerate(angle_columns(system)):
                M = ca.mtimes(_matrix(system, columns, phi[j], into), M)
            maps[into] = ca.Function("into_frame" if into else "from_frame", [phi], [M])
        self.into_frame, self.from_frame = maps[True], maps[False]

    def numeric(self, into: bool, phi: np.ndarray, m: np.ndarray) -> np.ndarray:
        M = (self.into_frame if into else self.from_frame)(np.asarray(phi, dtype=float))
        return np.asarray(ca.mtimes(M, ca.DM(m))).ravel()


def rotation_of(system: CompiledSystem) -> Rotation | None:
    """The frame maps of ``system`` (built once and shared), None where its basis is not
    closed under them or it has no angle states."""
    if "rotation" not in system.functions:
        try:
            system.functions["rotation"] = Rotation(system) if system.angle_states else None
        except NotClosed:
            system.functions["rotation"] = None
    return system.functions["rotation"]
