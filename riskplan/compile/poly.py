"""Sparse multivariate polynomials with numpy: the compiler's workhorse.

Exponents of up to seven variables are packed into one int64 word (8 bits each), so a
product of two polynomials is an outer sum of integer keys and an outer product of
coefficients, and collecting like terms is one ``numpy.unique``. A polynomial also keeps,
for every coefficient, the sum of the absolute values that went into it: a coefficient
that is tiny next to that sum is a cancellation (round-off of an exact zero, for example
from cos^2 + sin^2 = 1), and is dropped so that it cannot add spurious monomials to the
moment basis.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

BITS = 8
PER_WORD = 7
MAX_DEGREE = (1 << BITS) - 1
CANCELLATION = 1e-11


class CoefficientOverflow(ArithmeticError):
    """A coefficient left floating point's range (Inf or NaN)."""


@dataclass(frozen=True)
class Space:
    """The variables of the polynomials of one compilation, in a fixed order."""

    names: tuple[str, ...]

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def words(self) -> int:
        return max(1, -(-self.size // PER_WORD))

    def index(self, name: str) -> int:
        return self.names.index(name)

    def pack(self, exponents: np.ndarray) -> np.ndarray:
        """Rows of exponents (n, size) -> keys (n, words)."""
        exponents = np.asarray(exponents, dtype=np.int64).reshape(-1, self.size)
        keys = np.zeros((exponents.shape[0], self.words), dtype=np.int64)
        for i in range(self.size):
            keys[:, i // PER_WORD] += exponents[:, i] << (BITS * (i % PER_WORD))
        return keys

    def unpack(self, keys: np.ndarray) -> np.ndarray:
        out = np.empty((keys.shape[0], self.size), dtype=np.int64)
        for i in range(self.size):
            out[:, i] = self.column(keys, i)
        return out

    def column(self, keys: np.ndarray, i: int) -> np.ndarray:
        """The exponents of variable ``i`` in ``keys``: one column of :meth:`unpack`."""
        return (keys[:, i // PER_WORD] >> (BITS * (i % PER_WORD))) & MAX_DEGREE

    def unit(self, i: int, power: int = 1) -> np.ndarray:
        row = np.zeros(self.size, dtype=np.int64)
        row[i] = power
        return self.pack(row)[0]


class Poly:
    """sum_k coefs[k] * prod_i x_i^{e_ki}, with keys packed by a :class:`Space`."""

    __slots__ = ("space", "keys", "coefs", "mags", "degree")

    def __init__(self, space: Space, keys: np.ndarray, coefs: np.ndarray,
                 mags: np.ndarray | None = None, degree: int = 0, canonical: bool = False):
        self.space = space
        self.keys = keys
        self.coefs = coefs
        self.mags = np.abs(coefs) if mags is None else mags
        self.degree = degree
        if not canonical:
            self._canonicalize()

    # -- construction --------------------------------------------------------------
    @classmethod
    def constant(cls, space: Space, value: float) -> Poly:
        keys = np.zeros((1, space.words), dtype=np.int64)
        return cls(space, keys, np.array([float(value)]))

    @classmethod
    def variable(cls, space: Space, name_or_index: str | int, power: int = 1) -> Poly:
        i = space.index(name_or_index) if isinstance(name_or_index, str) else name_or_index
        keys = space.unit(i, power)[None, :]
        return cls(space, keys, np.array([1.0]), degree=power)

    def _canonicalize(self) -> None:
        if self.keys.shape[0] == 0:
            self.keys = np.zeros((0, self.space.words), dtype=np.int64)
            self.coefs = np.zeros(0)
            self.mags = np.zeros(0)
            return
        if not np.all(np.isfinite(self.coefs)):
            raise CoefficientOverflow("polynomial coefficient is Inf or NaN")
        unique, inverse = _unique_rows(self.keys)
        coefs = np.bincount(inverse, weights=self.coefs, minlength=len(unique))
        mags = np.bincount(inverse, weights=self.mags, minlength=len(unique))
        keep = np.abs(coefs) > CANCELLATION * mags
        self.keys = unique[keep]
        self.coefs = coefs[keep]
        self.mags = mags[keep]

    # -- arithmetic ----------------------------------------------------------------
    def __len__(self) -> int:
        return self.keys.shape[0]

    def __add__(self, other: Poly | float) -> Poly:
        if not isinstance(other, Poly):
            other = Poly.constant(self.space, float(other))
        return Poly(self.space, np.vstack([self.keys, other.keys]),
                    np.concatenate([self.coefs, other.coefs]),
                    np.concatenate([self.mags, other.mags]), max(self.degree, other.degree))

    __radd__ = __add__

    def __neg__(self) -> Poly:
        return Poly(self.space, self.keys, -self.coefs, self.mags, self.degree, canonical=True)

    def __sub__(self, other: Poly | float) -> Poly:
        return self + (-other if isinstance(other, Poly) else -float(other))

    def scale(self, factor: float) -> Poly:
        if factor == 0:
            return Poly(self.space, self.keys[:0], self.coefs[:0], self.mags[:0], 0, canonical=True)
        return Poly(self.space, self.keys, self.coefs * factor, self.mags * abs(factor),
                    self.degree, canonical=True)

    def __mul__(self, other: Poly | float) -> Poly:
        if not isinstance(other, Poly):
            return self.scale(float(other))
        degree = self.degree + other.degree
        if degree > MAX_DEGREE:
            raise OverflowError(f"polynomial degree {degree} exceeds {MAX_DEGREE}")
        keys = (self.keys[:, None, :] + other.keys[None, :, :]).reshape(-1, self.space.words)
        with np.errstate(over="ignore", invalid="ignore"):
            coefs = np.multiply.outer(self.coefs, other.coefs).ravel()
            mags = np.multiply.outer(self.mags, other.mags).ravel()
        return Poly(self.space, keys, coefs, mags, degree)

    __rmul__ = __mul__

    def __pow__(self, n: int) -> Poly:
        result = Poly.constant(self.space, 1.0)
        base = self
        while n:
            if n & 1:
                result = result * base
            n >>= 1
            if n:
                base = base * base
        return result

    # -- inspection ------------------------------------------------------------------
    def exponents(self) -> np.ndarray:
        return self.space.unpack(self.keys)

    def substitute_constants(self, values: dict[int, float]) -> Poly:
        """Replace variables (by index) with numbers."""
        exps = self.exponents()
        coefs = self.coefs.copy()
        mags = self.mags.copy()
        for i, value in values.items():
            factor = value ** exps[:, i]
            coefs *= factor
            mags *= np.abs(factor)
            exps[:, i] = 0
        return Poly(self.space, self.space.pack(exps), coefs, mags, self.degree)


class BatchPoly:
    """Polynomials of measured numbers at several points at once: one set of monomials,
    coefficients of shape (terms, points). No coefficient is dropped as a cancellation (a
    coefficient small against the numbers behind it is a real value here, for example
    (r - 30000)^2 at r = 30000.7), and ``errors`` holds a first-order bound on each
    coefficient's rounding error:

    - a sum of n like terms: the sum of their errors plus (n - 1) u sum |terms|;
    - a product of terms a, b: |a| err(b) + err(a) |b| + u |a b|.

    Supports what expression trees use: + - * by polynomials and numbers, / by numbers,
    integer powers, and sin/cos of constants (:meth:`apply`)."""

    __slots__ = ("space", "keys", "coefs", "errors")
    UNIT = 2.0**-53

    def __init__(self, space: Space, keys: np.ndarray, coefs: np.ndarray, errors: np.ndarray,
                 canonical: bool = False):
        self.space, self.keys, self.coefs, self.errors = space, keys, coefs, errors
        if not canonical:
            self._canonicalize()

    @classmethod
    def constant(cls, space: Space, values: np.ndarray) -> BatchPoly:
        values = np.atleast_1d(np.asarray(values, dtype=float))[None, :]
        return cls(space, np.zeros((1, space.words), dtype=np.int64), values, np.zeros_like(values), True)

    @classmethod
    def variable(cls, space: Space, name: str, points: int) -> BatchPoly:
        return cls(space, _unit_key(space, name), np.ones((1, points)), np.zeros((1, points)), True)

    @property
    def points(self) -> int:
        return self.coefs.shape[1]

    def _canonicalize(self) -> None:
        if not np.all(np.isfinite(self.coefs)):
            raise CoefficientOverflow("polynomial coefficient is Inf or NaN")
        unique, inverse = _unique_rows(self.keys)
        n = len(unique)
        if n == len(self.keys):
            order = np.argsort(inverse)
            self.keys, self.coefs, self.errors = unique, self.coefs[order], self.errors[order]
            return
        order = np.argsort(inverse, kind="stable")
        starts = np.flatnonzero(np.r_[True, np.diff(inverse[order]) != 0])
        coefs = np.add.reduceat(self.coefs[order], starts, axis=0)
        errors = np.add.reduceat(self.errors[order], starts, axis=0)
        absolute = np.add.reduceat(np.abs(self.coefs[order]), starts, axis=0)
        count = np.diff(np.r_[starts, len(order)])[:, None]
        self.keys, self.coefs = unique, coefs
        self.errors = errors + (count - 1) * self.UNIT * absolute

    def _lift(self, other: BatchPoly | float) -> BatchPoly:
        if isinstance(other, BatchPoly):
            return other
        return BatchPoly.constant(self.space, np.full(self.points, float(other)))

    def __add__(self, other: BatchPoly | float) -> BatchPoly:
        other = self._lift(other)
        return BatchPoly(self.space, np.vstack([self.keys, other.keys]), np.vstack([self.coefs, other.coefs]),
                         np.vstack([self.errors, other.errors]))

    __radd__ = __add__

    def __neg__(self) -> BatchPoly:
        return BatchPoly(self.space, self.keys, -self.coefs, self.errors, True)

    def __sub__(self, other: BatchPoly | float) -> BatchPoly:
        return self + (-self._lift(other))

    def __rsub__(self, other: float) -> BatchPoly:
        return (-self) + other

    def __mul__(self, other: BatchPoly | float) -> BatchPoly:
        if not isinstance(other, BatchPoly):
            factor = float(other)
            coefs = self.coefs * factor
            return BatchPoly(self.space, self.keys, coefs, self.errors * abs(factor) + self.UNIT * np.abs(coefs), True)
        keys = (self.keys[:, None, :] + other.keys[None, :, :]).reshape(-1, self.space.words)
        a, b = self.coefs[:, None, :], other.coefs[None, :, :]
        ea, eb = self.errors[:, None, :], other.errors[None, :, :]
        with np.errstate(over="ignore", invalid="ignore"):
            coefs = a * b
            errors = np.abs(a) * eb + ea * np.abs(b) + self.UNIT * np.abs(coefs)
        return BatchPoly(self.space, keys, coefs.reshape(-1, self.points), errors.reshape(-1, self.points))

    __rmul__ = __mul__

    def __truediv__(self, other: float) -> BatchPoly:
        if isinstance(other, BatchPoly):
            raise TypeError("division by a polynomial")
        return self * (1.0 / float(other))

    def apply(self, func) -> BatchPoly:
        """``func`` (sin, cos) of a constant polynomial, pointwise."""
        if self.keys.shape[0] > 1 or self.keys.any():
            raise TypeError("sin/cos of a random quantity")
        values = func(self.coefs[0])
        return BatchPoly.constant(self.space, values)

    def exponents(self) -> np.ndarray:
        return self.space.unpack(self.keys)


@lru_cache(maxsize=1024)
def _unit_key(space: Space, name: str) -> np.ndarray:
    key = space.unit(space.index(name))[None, :]
    key.setflags(write=False)
    return key


def _unique_rows(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if keys.shape[1] == 1:
        unique, inverse = np.unique(keys[:, 0], return_inverse=True)
        return unique[:, None], inverse.ravel()
    single = _one_word(keys)
    if single is not None:
        _, index, inverse = np.unique(single, return_index=True, return_inverse=True)
        return keys[index], inverse.ravel()
    contiguous = np.ascontiguousarray(keys)
    view = contiguous.view(np.dtype((np.void, contiguous.dtype.itemsize * keys.shape[1]))).ravel()
    _, index, inverse = np.unique(view, return_index=True, return_inverse=True)
    return contiguous[index], inverse.ravel()


def _packed(columns: Iterable[np.ndarray], rows: int) -> np.ndarray | None:
    """Columns of ``rows`` non-negative integers as one integer per row, the first column the
    most significant, each in as many bits as its largest value needs (None past 62 bits):
    sorting the integers orders the rows lexicographically."""
    single, used = np.zeros(rows, dtype=np.int64), 0
    for values in columns:
        width = int(values.max()).bit_length() if rows else 0
        used += width
        if used > 62:
            return None
        single = (single << width) | values
    return single


def _one_word(keys: np.ndarray) -> np.ndarray | None:
    """Multi-word keys as one integer each, the exponents of only the variables that occur
    (see :func:`_packed`): a polynomial of 27 variables in 4 words usually has a few, and
    sorting one integer per key is several times faster than sorting their bytes (aerial's
    order-6 rows: E[q^6] of a ball with 24 parameters in the space)."""
    def fields() -> Iterator[np.ndarray]:
        for w in range(keys.shape[1]):
            column = keys[:, w]
            present = int(np.bitwise_or.reduce(column)) if len(column) else 0
            for field in range(PER_WORD):
                if (present >> (BITS * field)) & MAX_DEGREE:
                    yield (column >> (BITS * field)) & MAX_DEGREE

    return _packed(fields(), len(keys))


def unique_exponent_rows(exps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(exps, axis=0, return_inverse=True)`` for rows of non-negative exponents, in
    the same (lexicographic) order, through :func:`_packed` where the rows fit in 62 bits
    (sorting rows as structured records took 33 s of the 81 s compile of underwater_feasible
    at order 8)."""
    exps = np.asarray(exps, dtype=np.int64)
    packed = (_packed((exps[:, j] for j in range(exps.shape[1])), len(exps))
              if exps.ndim == 2 and exps.size and exps.min() >= 0 else None)
    if packed is None:
        unique, inverse = np.unique(exps, axis=0, return_inverse=True)
        return unique, inverse.ravel()
    _, index, inverse = np.unique(packed, return_index=True, return_inverse=True)
    return exps[index], inverse.ravel()


def reduce_pythagorean(poly: Poly, pairs: Sequence[tuple[int, int]]) -> Poly:
    """Rewrite s^2 as 1 - c^2 for every (c, s) pair, so that s appears to power 0 or 1."""
    space = poly.space
    for ci, si in pairs:
        two_s = space.unit(si, 2)
        two_c = space.unit(ci, 2)
        while True:
            mask = space.column(poly.keys, si) >= 2
            if not mask.any():
                break
            keep = ~mask
            rows = poly.keys[mask] - two_s
            keys = np.vstack([poly.keys[keep], rows, rows + two_c])
            coefs = np.concatenate([poly.coefs[keep], poly.coefs[mask], -poly.coefs[mask]])
            mags = np.concatenate([poly.mags[keep], poly.mags[mask], poly.mags[mask]])
            poly = Poly(space, keys, coefs, mags, poly.degree)
    return poly
