"""Whether the controls move only the means of the states.

Where every state's update is affine in the states, with coefficients free of the controls
and of the noise, and no term multiplies a control with a noise,

    x(k+1) = A_k x(k) + b_k(u_k) + c_k(w_k)        (A_k, b_k, c_k may depend on t),

the deviation e = x - E[x] obeys e(k+1) = A_k e(k) + c_k(w_k) - E[c_k(w_k)]: its moments do not
depend on the controls, which move the means only. Single and double integrators with
additive noise are such systems; a unicycle (cos of a state), a speed multiplying a noise,
or a noise multiplying a state are not. :mod:`riskplan.nlp.means` uses this to write single
shooting's moments as the binomial shift of fixed central moments by the means.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from riskplan.compile.augment import Augmenter
from riskplan.compile.poly import Poly
from riskplan.spec.expressions import symbols


def fixed_spread(aug: Augmenter, updates: dict[str, Poly]) -> bool:
    """True if the updates (over ``aug``'s space: augmented variables, known atoms, noise,
    parameters) have the form above."""
    if aug.atoms.angle_states or set(updates) != set(aug.aug_names):
        return False
    n_aug, n_known = len(aug.aug_names), len(aug.known_names)
    controls = set(aug.problem.control_names)
    moving = [n_aug + i for i, tree in enumerate(aug.known_trees) if symbols(tree) & controls]
    noise = list(range(n_aug + n_known, n_aug + n_known + len(aug.noise_names)))
    for poly in updates.values():
        exps = poly.exponents()
        degree = exps[:, :n_aug].sum(axis=1)
        control = exps[:, moving].sum(axis=1) > 0 if moving else np.zeros(len(exps), dtype=bool)
        noisy = exps[:, noise].sum(axis=1) > 0 if noise else np.zeros(len(exps), dtype=bool)
        if np.any(degree > 1) or np.any((degree == 1) & (control | noisy)) or np.any(control & noisy):
            return False
    return True


def moments_read(needs: dict[str, Callable[[int], list[tuple[int, ...]]]], orders: dict[str, int]) -> int:
    """How many moments the chance rows read (their E[q^j], for each constraint's ``needs``
    at its order above 2): where the controls move only the means, the NLP's cost grows with
    these monomials of the means, not with the closure."""
    read: set[tuple[int, ...]] = set()
    for name, order in orders.items():
        if order > 2:
            read.update(needs[name](order))
    return len(read)
