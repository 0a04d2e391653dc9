"""Cantelli's inequality: distribution-free. B(rho) = rho, i.e. Var <= Delta/(1-Delta) E[q]^2."""

from __future__ import annotations

from riskplan.bounds.base import Bound


class Cantelli(Bound):
    name = "cantelli"
    certification = "certified (Cantelli, distribution-free)"

    def rho_max(self, risk: float) -> float:
        return min(risk, 1.0)

    def rho_max_expr(self, risk):
        import casadi as ca

        return ca.fmin(risk, 1.0)

    def risk_of_rho(self, rho):
        return rho
