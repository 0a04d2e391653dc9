"""A constraint's moments of q at its steps, with their error bounds, from the rows the
compiler made (E[q^j] = rows_j . m) and the state moments' errors: as they are, and about
a number c per step (the certification's centred check and proof, riskplan.solve.certify)."""

from __future__ import annotations

from math import comb
from typing import Any

import numpy as np

UNIT = 2.0**-53


def row_values(rows: np.ndarray, mags: np.ndarray | None, m: np.ndarray, e: np.ndarray,
               steps: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """rows . m at the steps, and its error: the moments' errors through |rows|, the rounding
    of the sum, and the rows' own rounding bounds (``mags``) times |m|."""
    ms, es = m[steps], e[steps]
    with np.errstate(all="ignore"):
        value = np.einsum("rn,rn->r", rows, ms)
        absolute = np.einsum("rn,rn->r", np.abs(rows), np.abs(ms))
        error = (np.einsum("rn,rn->r", np.abs(rows), es) + (rows.shape[1] + 2) * UNIT * absolute
                 + (np.einsum("rn,rn->r", mags, np.abs(ms)) if mags is not None else 0.0))
    return value, error


def centred_moments(c: Any, about: np.ndarray, m: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """E[(q - about)^j] and their errors, j <= order, at every step, from rows combined
    before the state moments are multiplied in. For q far from 0 against its spread (a tiny
    risk) the raw moments' errors are those of q - E[q] times powers of E[q] and move
    together; bounded one by one they fill the raw Hankel matrix, whose smallest eigenvalue
    is of the order (sd / E[q])^(order), while about E[q] it is of order 1."""
    R, order = len(c.steps), c.order
    EY, errY = np.zeros((R, order + 1)), np.zeros((R, order + 1))
    for j in range(order + 1):
        weights = np.array([[comb(j, i) * (-a) ** (j - i) for i in range(j + 1)] for a in about])  # (R, j + 1)
        rows = np.einsum("ri,rin->rn", weights, c.powers[:, : j + 1, :])
        # forming the rows rounds each by the sum of its parts; the parts' own rounding bounds
        parts = np.einsum("ri,rin->rn", np.abs(weights), np.abs(c.powers[:, : j + 1, :]))
        mags = (j + 2) * UNIT * parts
        if c.powers_mag is not None:
            mags = mags + np.einsum("ri,rin->rn", np.abs(weights), c.powers_mag[:, : j + 1, :])
        EY[:, j], errY[:, j] = row_values(rows, mags, m, e, c.steps)
    return EY, errY
