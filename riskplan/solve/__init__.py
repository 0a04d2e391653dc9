"""Stage 4: solve the moment NLP (IPOPT), search for certifiable plans, map statuses."""

from riskplan.solve.planner import SolveResult, solve
from riskplan.solve.search import MinRisk, initial_guess, min_risk

__all__ = ["MinRisk", "SolveResult", "initial_guess", "min_risk", "solve"]
