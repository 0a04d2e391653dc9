"""Univariate polynomials written as sums of squares, for the moments bound's full certificate.

Every certificate g of :mod:`riskplan.bounds.moments` (g >= 0 on the real line, g >= 1 on
t <= 0) is, by the Markov-Lukacs theorem,

    g = A^2 + B^2   and   g - 1 = C^2 + D^2 + (-t) (E^2 + F^2)

with A, B, C, D of degree d and E, F of degree d - 1 (a polynomial >= 0 on the real line is
a sum of two squares; one >= 0 on t <= 0 is such a sum plus -t times another). These six
polynomials are what the NLP optimizes where the one-square form h^2 falls short of the best
bound (see :mod:`riskplan.nlp.extras`); here they are found for a given g, to start from.

Coefficients are in increasing powers of t throughout (numpy.polynomial's order).
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import polynomial as P

#: a polynomial is lifted by this much (relative) before its roots are split into conjugate
#: pairs, so that double real roots (where g touches 0 or 1) become near-real pairs
LIFT = 1e-7


def two_squares(p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) with A^2 + B^2 = p for p >= 0 on the real line (even degree, positive leading
    coefficient), up to the small lift: P = sqrt(lead) prod (t - r) over the roots r of
    the lifted p in the upper half plane, A = Re P, B = Im P."""
    p = np.trim_zeros(np.asarray(p, dtype=float), "b")
    degree = len(p) - 1
    if degree == 0:
        return np.array([np.sqrt(max(p[0], 0.0))]), np.zeros(1)
    assert degree % 2 == 0 and p[-1] > 0, "a polynomial >= 0 everywhere has even degree"
    lifted = p + LIFT * np.max(np.abs(p)) * _one_plus_square(degree // 2)
    roots = P.polyroots(lifted)
    upper = sorted(roots, key=lambda r: -r.imag)[: degree // 2]
    poly = np.sqrt(lifted[-1]) * P.polyfromroots(upper)
    return poly.real.copy(), poly.imag.copy()


def half_line_squares(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(C, D, E, F) with C^2 + D^2 + (-t)(E^2 + F^2) = p for p >= 0 on t <= 0 (degree 2d):
    p(-s^2) >= 0 for every real s is two squares A(s)^2 + B(s)^2, and the even and odd parts
    of A and B in s give C, D and E, F."""
    p = np.trim_zeros(np.asarray(p, dtype=float), "b")
    degree = len(p) - 1
    assert degree % 2 == 0, "the certificate's degree is even"
    in_s = np.zeros(2 * degree + 1)
    in_s[::2] = p * (-1.0) ** np.arange(degree + 1)    # p(-s^2)
    A, B = two_squares(in_s)
    d = degree // 2

    def parts(poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        full = np.zeros(2 * d + 1)
        full[: len(poly)] = poly
        even, odd = full[::2], full[1::2]           # poly(s) = even(s^2) + s odd(s^2)
        signs_even = (-1.0) ** np.arange(len(even))  # even(s^2) at s^2 = -t
        signs_odd = (-1.0) ** np.arange(len(odd))
        return even * signs_even, odd * signs_odd

    C, E = parts(A)
    D, F = parts(B)
    return C, D, E, F


def _one_plus_square(d: int) -> np.ndarray:
    """(1 + t^2)^d: positive everywhere, of the polynomial's degree."""
    out = np.ones(1)
    for _ in range(d):
        out = np.asarray(P.polymul(out, [1.0, 0.0, 1.0]), dtype=float)
    return out


def square_sum(*polys: np.ndarray) -> np.ndarray:
    """sum of the squares of ``polys``."""
    out = np.zeros(1)
    for poly in polys:
        out = np.asarray(P.polyadd(out, P.polymul(poly, poly)), dtype=float)
    return out
