"""The best bound on Prob(q <= 0) from the moments E[q^j], j <= 2d, valid for every
distribution with those moments (Chebyshev-Markov-Stieltjes), and certificates for it.

For moments whose Hankel matrix H = [E q^(i+j)], i, j = 0..d, is positive definite, the
largest Prob(q <= 0) over all distributions with these moments is the mass that the
canonical representation through 0 puts on (-inf, 0]: the (d+1)-point quadrature with one
node fixed at 0 that matches the moments up to 2d (Karlin and Studden 1966, ch. XII;
Bertsimas and Popescu 2005 give it as the value of a univariate sum-of-squares program). Its
nodes are the eigenvalues of the Jacobi matrix of q's orthogonal polynomials with the last
diagonal entry chosen so that 0 is one (Golub 1973), its weights the squared first
components of the eigenvectors.

A bound is certified by a polynomial g of degree 2d with g >= 0 on the real line and
g >= 1 on q <= 0: then Prob(q <= 0) <= E[g(q)], a linear function of the moments, so that
their error estimate carries over exactly. Two certificates are built:

- the optimal one: g interpolates 1 at the nonpositive nodes and 0 (touching) at the
  positive ones, and its conditions are checked numerically (critical points);
- the one-square form g = h^2, h(q) = 1 + sum_j c_j (-q)^j with c_j >= 0, valid by
  construction; its best c is a small quadratic program. It equals the optimum exactly when
  every node of the canonical representation but 0 is positive (then h is proportional to
  prod (1 - q / x_i), whose coefficients in -q are positive), and is what the NLP optimizes.

Moments are used normalized, E[q^j] / E[q^2]^(j/2), which leaves every bound unchanged.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from riskplan.bounds.cantelli import Cantelli

#: the orders offered (number of moments of q used)
ORDERS = (4, 6, 8)
#: a node within this (normalized units) of 0 counts as at 0
NODE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Certificate:
    """Prob(q <= 0) <= sum_j g[j] E[q^j] for every distribution: ``g`` in powers of q (raw
    units), with the moments of q it was built from."""

    g: np.ndarray
    moments: np.ndarray       # E[q^j], j = 0..2d
    kind: str                 # "optimal" | "one-square"

    def value(self, moments: np.ndarray) -> float:
        return float(np.dot(self.g, moments[: len(self.g)]))

    def to_json(self) -> dict[str, object]:
        return {"g": [float(v) for v in self.g], "moments": [float(v) for v in self.moments], "kind": self.kind}


def normalized(moments: np.ndarray) -> tuple[np.ndarray, float]:
    """(E[q^j] / s^j, s) with s = sqrt(E[q^2]) and E[q^0] = 1."""
    moments = np.asarray(moments, dtype=float)
    s = math.sqrt(moments[2]) if moments[2] > 0 else 1.0
    return moments / s ** np.arange(len(moments)), s


def hankel(mu: np.ndarray) -> np.ndarray:
    d = (len(mu) - 1) // 2
    return np.array([[mu[i + j] for j in range(d + 1)] for i in range(d + 1)])


def smallest_hankel_eigenvalue(mu: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(hankel(mu))[0])


def canonical_through_zero(mu: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Nodes and weights of the canonical representation through 0 of the normalized
    moments ``mu`` (mu[0] = 1, length 2d + 1); None if H is not positive definite."""
    d = (len(mu) - 1) // 2
    try:
        R = np.linalg.cholesky(hankel(mu)).T     # H = R' R, R upper triangular
    except np.linalg.LinAlgError:
        return None
    # Golub-Welsch: the recurrence p_{j+1} = (x - a_j) p_j - b_j p_{j-1} from R
    a = np.zeros(d + 1)
    b = np.zeros(d + 1)
    for j in range(d):
        a[j] = R[j, j + 1] / R[j, j] - (R[j - 1, j] / R[j - 1, j - 1] if j else 0.0)
    for j in range(1, d + 1):
        b[j] = (R[j, j] / R[j - 1, j - 1]) ** 2
    # monic p_d(0), p_{d-1}(0); the last diagonal entry that makes 0 a node
    p_prev, p = 1.0, -a[0]
    for j in range(1, d):
        p_prev, p = p, -a[j] * p - b[j] * p_prev
    if p == 0.0:
        return None
    a[d] = -b[d] * p_prev / p
    J = np.diag(a) + np.diag(np.sqrt(b[1:]), 1) + np.diag(np.sqrt(b[1:]), -1)
    nodes, vectors = np.linalg.eigh(J)
    return nodes, mu[0] * vectors[0] ** 2


def best_bound(moments: np.ndarray) -> float:
    """The Chebyshev-Markov-Stieltjes bound on Prob(q <= 0) from E[q^j], j = 0..2d (1 where
    the moments are not those of a distribution with a positive definite Hankel matrix)."""
    mu, _ = normalized(moments)
    rep = canonical_through_zero(mu)
    if rep is None:
        return 1.0
    nodes, weights = rep
    return float(min(np.sum(weights[nodes <= NODE_TOLERANCE]), 1.0))


def _signed_hankel(mu: np.ndarray) -> np.ndarray:
    """E[h^2] = c' H c for h(q) = sum_j c_j (-q)^j."""
    d = (len(mu) - 1) // 2
    return np.array([[(-1) ** (i + j) * mu[i + j] for j in range(d + 1)] for i in range(d + 1)])


def one_square_coefficients(mu: np.ndarray) -> tuple[np.ndarray, float]:
    """The best c >= 0 (c_0 = 1) of the one-square certificate for normalized moments:
    min c' H c, solved exactly by trying every set of free coefficients (2^d small systems;
    the problem is convex, so the best KKT point found is the optimum; ties go to the first
    set in order of size, then lexicographic). The systems of one size are solved as one
    stack (order 8: four calls instead of fifteen)."""
    H = _signed_hankel(mu)
    d = H.shape[0] - 1
    best_c, best = np.r_[1.0, np.zeros(d)], float(H[0, 0])
    for size in range(1, d + 1):
        sets = np.array(list(itertools.combinations(range(1, d + 1), size)))
        sets, solutions = _solved_sets(H, sets)
        feasible = np.all(solutions >= 0, axis=1)
        for idx, sol in zip(sets[feasible], solutions[feasible]):
            c = np.r_[1.0, np.zeros(d)]
            c[idx] = sol
            value = float(c @ H @ c)
            if value < best:
                best_c, best = c, value
    return best_c, best


def _solved_sets(H: np.ndarray, sets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """H[I, I] c_I = -H[I, 0] for each row I of ``sets`` (one size), as one stack; where a
    block is singular, one by one, without those that are."""
    blocks, rhs = H[sets[:, :, None], sets[:, None, :]], -H[sets, 0]
    try:
        return sets, np.linalg.solve(blocks, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        kept, solutions = [], []
        for i in range(len(sets)):
            try:
                solutions.append(np.linalg.solve(blocks[i], rhs[i]))
                kept.append(i)
            except np.linalg.LinAlgError:
                continue
        return sets[kept], np.array(solutions).reshape(len(kept), sets.shape[1])


def _one_square_g(c: np.ndarray, s: float) -> np.ndarray:
    """g = h^2 in powers of q (raw units) for h(q) = sum_j c_j (-q / s)^j."""
    h = np.array([c[j] * (-1.0 / s) ** j for j in range(len(c))])
    return np.convolve(h, h)


def optimal_g(nodes: np.ndarray, s: float) -> np.ndarray | None:
    """The polynomial of degree 2d (powers of q, raw units) that is 1 at the nonpositive
    nodes, 0 at the positive ones, with zero slope at every node but 0: the dual optimum of
    the canonical representation through 0 (``nodes`` normalized)."""
    x = nodes * s
    conditions, values = [], []
    degree = 2 * len(x) - 2
    powers = np.arange(degree + 1)
    for xi, normalized_node in zip(x, nodes):
        at_zero = abs(normalized_node) <= NODE_TOLERANCE
        conditions.append(xi ** powers)
        values.append(1.0 if normalized_node <= NODE_TOLERANCE else 0.0)
        if not at_zero:
            conditions.append(np.r_[0.0, powers[1:] * xi ** (powers[1:] - 1)])
            values.append(0.0)
    A = np.array(conditions)
    if A.shape != (degree + 1, degree + 1):
        return None
    try:
        return np.linalg.solve(A, np.array(values))
    except np.linalg.LinAlgError:
        return None


def margin_of(g: np.ndarray) -> tuple[float, float] | None:
    """(min of g on the real line, min of g on q <= 0), from its critical points; None if
    g is not bounded below (odd degree or negative leading coefficient)."""
    g = np.trim_zeros(np.asarray(g, dtype=float), "b")
    if len(g) % 2 == 0 or g[-1] <= 0:
        return None
    derivative = np.polynomial.polynomial.polyder(g)
    roots = np.polynomial.polynomial.polyroots(derivative) if len(derivative) > 1 else np.zeros(0)
    real = roots.real[np.abs(roots.imag) <= 1e-7 * (1 + np.abs(roots.real))]
    points = np.r_[real, 0.0]
    values = np.polynomial.polynomial.polyval(points, g)
    return float(values.min()), float(values[points <= 0].min())


def valid(g: np.ndarray) -> np.ndarray | None:
    """``g`` made a valid certificate: lifted and scaled by its numerical shortfall (g >= 0
    everywhere, g >= 1 on q <= 0), or None if it is far from one."""
    margins = margin_of(g)
    if margins is None:
        return None
    low, low_left = margins
    if low < -1e-6 or low_left < 1 - 1e-6:
        return None
    lift = max(-low, 0.0)
    g = g.copy()
    g[0] += lift
    if low_left + lift < 1.0:
        g = g / (low_left + lift)
    return g


def certificate(moments: np.ndarray) -> Certificate | None:
    """The best valid certificate at ``moments`` (E[q^j], j = 0..2d), or None when the
    Hankel matrix is not positive definite."""
    moments = np.asarray(moments, dtype=float)
    mu, s = normalized(moments)
    rep = canonical_through_zero(mu)
    if rep is None:
        return None
    c, _ = one_square_coefficients(mu)
    candidates = [Certificate(_one_square_g(c, s), moments, "one-square")]
    g = optimal_g(rep[0], s)
    checked = valid(g) if g is not None else None
    if checked is not None:
        candidates.append(Certificate(checked, moments, "optimal"))
    return min(candidates, key=lambda cert: cert.value(moments))


# --- the registered bound ------------------------------------------------------------------


class Moments(Cantelli):
    """The best bound from E[q^j], j <= order (see the module). Where only E[q] and E[q^2]
    are at hand (phase 1's ratio, the min-risk search) it is Cantelli's, which it never
    exceeds; there a ratio below Cantelli's kappa does not prove a risk out of reach."""

    name = "moments"
    certification = "certified (best bound from the moments of q, distribution-free)"
    ratio_is_necessary = False


__all__ = ["ORDERS", "Certificate", "Moments", "best_bound", "certificate", "one_square_coefficients", "recheck",
           "shift_magnitudes", "shifted_coefficients"]


def shifted_coefficients(g: np.ndarray, about: float) -> np.ndarray:
    """h with sum_j g_j q^j = sum_i h_i (q - about)^i (Taylor's coefficients at ``about``)."""
    n = len(g)
    return np.array([sum(math.comb(j, i) * about ** (j - i) * g[j] for j in range(i, n)) for i in range(n)])


def shift_magnitudes(g: np.ndarray, about: float) -> np.ndarray:
    """sum_j C(j, i) |about|^(j-i) |g_j|: what each h_i is summed from (its rounding is a few
    units of it)."""
    n = len(g)
    return np.array([sum(math.comb(j, i) * abs(about) ** (j - i) * abs(g[j]) for j in range(i, n)) for i in range(n)])


def recheck(entry: dict) -> str | None:
    """Recompute one exported certificate (``g``, ``moments``, ``moment_error``, ``bound``):
    None if g >= 0, g >= 1 on q <= 0 and E[g(q)] plus the moments' error is within the stated
    bound, else what fails. With ``centred`` (``about`` = c, ``h``, and the moments of q - c
    with their errors), E[g(q)] is sum_i h_i E[(q - c)^i] + sum_i |h_i| error_i, where h must be
    g in powers of q - c and those moments must agree with E[q^j] within both errors."""
    g = np.asarray(entry["g"], dtype=float)
    moments = np.asarray(entry["moments"], dtype=float)[: len(g)]
    errors = np.asarray(entry.get("moment_error") or np.zeros(len(g)), dtype=float)[: len(g)]
    margins = margin_of(g)
    if margins is None or margins[0] < -1e-12 * max(1.0, float(np.max(np.abs(g)))) or margins[1] < 1 - 1e-9:
        return "g is not >= 0 everywhere and >= 1 on q <= 0"
    value = float(np.dot(g, moments) + np.dot(np.abs(g), errors))
    centred = entry.get("centred")
    if centred is not None:
        why = _recheck_centred(g, moments, errors, centred)
        if why is not None:
            return why
        h, y, ey = (np.asarray(centred[k], dtype=float) for k in ("h", "moments", "moment_error"))
        value = min(value, float(np.dot(h, y) + np.dot(np.abs(h), ey)))
    if not value <= float(entry["bound"]) * (1 + 1e-9) + 1e-15:
        return f"E[g(q)] = {value:.6g} exceeds the stated bound {float(entry['bound']):.6g}"
    return None


def _recheck_centred(g: np.ndarray, moments: np.ndarray, errors: np.ndarray, centred: dict) -> str | None:
    about = float(centred["about"])
    h, y, ey = (np.asarray(centred[k], dtype=float) for k in ("h", "moments", "moment_error"))
    if not len(h) == len(y) == len(ey) == len(g):
        return "the centred certificate's lengths differ from g's"
    parts = shift_magnitudes(g, about)
    if np.any(np.abs(h - shifted_coefficients(g, about)) > 1e-12 * parts + 1e-300):
        return "h is not g in powers of q - about"
    for j in range(len(g)):
        weights = np.array([math.comb(j, i) * (-about) ** (j - i) for i in range(j + 1)])
        raw = float(np.dot(weights, moments[: j + 1]))
        slack = float(np.dot(np.abs(weights), errors[: j + 1] + 1e-15 * np.abs(moments[: j + 1]))) + ey[j]
        if abs(raw - y[j]) > slack:
            return f"the moments of q - about disagree with those of q at power {j}"
    return None
