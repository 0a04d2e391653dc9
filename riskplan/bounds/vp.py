"""The one-sided Vysochanskij-Petunin bound (paper eq. rc_s_2): q must be unimodal.

B(rho) = max(4/9 rho, 4/3 rho - 1/3). B(rho) <= Delta is the pair (4/9) Var <= Delta E[q^2]
and (4/3) Var <= (Delta + 1/3) E[q^2]; the paper keeps only the first, which is the whole
set for Delta <= 1/6.
"""

from __future__ import annotations

import numpy as np

from riskplan.bounds.base import Bound


class VysochanskijPetunin(Bound):
    name = "vp"
    certification = "certified under the unimodality assumption (VP)"

    def rho_max(self, risk: float) -> float:
        return min(9.0 * risk / 4.0, (3.0 * risk + 1.0) / 4.0, 1.0)

    def rho_max_expr(self, risk):
        import casadi as ca

        return ca.fmin(ca.fmin(9.0 * risk / 4.0, (3.0 * risk + 1.0) / 4.0), 1.0)

    def risk_of_rho(self, rho):
        return np.maximum(4.0 / 9.0 * rho, 4.0 / 3.0 * rho - 1.0 / 3.0)
