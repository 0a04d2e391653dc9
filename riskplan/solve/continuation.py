"""Risk continuation for multiple shooting's fallback variables.

Multiple shooting in central moments (riskplan.nlp.central) converges from a start near the
plan, but from a steered start far from a tight plan it can wander into a region where the
chance rows cannot be improved: on tests/assets/homotopy/unicycle_ellipse (default bound,
risk 0.05) the unicycle stopped beside the ellipse and IPOPT ran out of iterations from
both starts, where single shooting finds 18.806. At four times the risks the same start
converges in 8 iterations, and from each plan the next, tighter level converges in 10-22:
risks x4, x2.5, x1.6, x1.25, then the file's, 62 iterations in all to single shooting's
plan (18.806152) from both starts. Each level is solved about the previous level's plan
(the system re-centred on it), and a level that does not converge still hands on where it
stopped (from x2 directly the solve failed, and x1.4 from its point converged). Every
constraint's risk is loosened, a mission risk is not.

The levels come after a direct attempt, not instead of it, and with iterations of their
own: integrator_post converges directly in 11 iterations from each start, where through the
levels one start failed; tests/assets/methods/far_post's start converges directly in more
than a third of the attempt's share, and with the levels in the rest it failed.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from riskplan.compile.centre import recentred
from riskplan.solve.ipopt import STATUS_MAP
from riskplan.status import Status

#: the risk levels' factors before the file's own, loosest first
FACTORS = (4.0, 2.5, 1.6, 1.25)
#: no risk is loosened beyond this
CAP = 0.5


def continued(system: Any, controls: np.ndarray, max_iter: int,
              main_solve: Callable[..., tuple[Any, Any, Any]]) -> tuple[Any, Any, Any]:
    """``main_solve(system, guess, max_iter, risks)`` (risks None: the file's) from
    ``controls``: first directly; unless that converges, at each level with ``max_iter``
    shared among them, the last at the file's risks with what is left. Returns the last
    (attempt, program, certification), the attempt's iterations counting every solve's."""
    direct = main_solve(system, controls, max_iter, None)
    if STATUS_MAP.get(direct[0].solver_status) is Status.SOLVED:
        return direct
    used, share = 0, max(max_iter // (len(FACTORS) + 1), 1)
    for factor in FACTORS:
        risks = {i: min(c.risk * factor, max(c.risk, CAP)) for i, c in enumerate(system.constraints)}
        attempt, _, _ = main_solve(recentred(system, controls), controls, share, risks)
        used += attempt.iterations
        if np.all(np.isfinite(attempt.controls)):
            controls = attempt.controls
    attempt, program, cert = main_solve(recentred(system, controls), controls, max(max_iter - used, share), None)
    attempt.iterations += used + direct[0].iterations
    return attempt, program, cert
