"""The solution JSON: its schema and how it is assembled."""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from riskplan import __version__
from riskplan.bounds import get as get_bound
from riskplan.status import Status


class RiskBounds(BaseModel):
    obstacles: dict[str, list[float]] = Field(description="bound per obstacle at k = 1..T")
    goal: float | None = Field(None, description="bound on missing the goal at k = T")
    mission: float | None = Field(None, description="with mission_risk: Boole's bound on hitting any obstacle at "
                                  "any step (the sum of the per-step bounds)")


class NlpSize(BaseModel):
    variables: int
    constraints: int
    transcription: Literal["single", "multiple"]


class Timings(BaseModel):
    model_config = ConfigDict(extra="allow")
    parse: float
    compile: float
    nlp_build: float
    solve: float
    total: float


class MinRisk(BaseModel):
    model_config = ConfigDict(extra="allow")
    goal: float | None = None
    obstacles: float | None = None


class StartOutcome(BaseModel):
    index: int
    label: str = Field(description="how the start was made: a side of each crossed obstacle, 'phase 1', "
                       "or 'random N'")
    objective: float | None
    certified: bool = Field(description="whether IPOPT converged at the start's plan and the bound certifies it "
                            "(a plan it certifies where IPOPT stopped short can still be the one kept)")
    constraints_hold: bool | None = Field(None, description="baselines: whether the method's own constraints "
                                          "hold at the start's plan (they certify nothing)")
    solver_status: str
    iterations: int
    seconds: float


class CoarsePlan(BaseModel):
    steps: int = Field(description="the coarse horizon's steps (the same total time)")
    dt: float
    status: Literal["solved", "infeasible", "solver_failed"]
    objective: float | None
    seconds: float
    used: bool = Field(description="whether the fine plan was solved from it (else from the usual starts)")


class LowOrderPlan(BaseModel):
    order: int = Field(description="the order every moments bound was capped at")
    status: Literal["solved", "infeasible", "solver_failed"]
    objective: float | None
    seconds: float
    starts: list[StartOutcome] = Field(description="the starts of that solve")
    used: bool = Field(description="whether the plan kept at the full orders came from its plan, one more start")
    as_is: bool = Field(False, description="whether the plan kept is its plan itself, which the full orders certify "
                        "as it is: IPOPT converged there from no start, or only to costlier plans")
    first: bool = Field(False, description="whether it was solved before the full orders' usual starts (full orders "
                        "carrying more than 500 moments), which then ran only where its plan was not certified there")
    full: list[str] = Field(default_factory=list, description="the constraints that the solve at the full orders "
                            "from its plan bounded with the full certificate from its start: binding at this order, "
                            "where at the full orders the best bound was below the one-square one")


class MoreMoments(BaseModel):
    order: int = Field(description="the order tried: the next above the one order auto took (4, 6 or 8)")
    took: int = Field(2, description="the order order auto took, whose moments certified no plan")
    moments: int | None = Field(description="the moments its closure carries; null where it needs more than 500")
    status: Literal["solved", "infeasible", "solver_failed"] | None = Field(
        description="the status of the solve with that order; null where it was not solved (over 500 moments)")
    objective: float | None
    seconds: float = Field(description="compiling and solving it")
    used: bool = Field(description="whether the plan kept is that solve's (not the order auto took)")


class HandoverPlan(BaseModel):
    status: Literal["solved", "infeasible", "solver_failed"] = Field(
        description="single shooting's, from the same starts: its plan is the one kept, or its verdict the solve's")
    objective: float | None = Field(description="single shooting's plan's cost")
    seconds: float = Field(description="single shooting's solve")
    every_start: bool = Field(description="whether every start of single shooting was certified")


class FullCertificate(BaseModel):
    constraints: list[str] = Field(description="the moments-bound constraints whose one-square certificate "
                                   "was near the risk while the best bound from the moments was lower")
    objective_before: float = Field(description="the plan's cost with the one-square certificates")
    objective: float | None = Field(description="the cost after solving again with full certificates")
    solver_status: str
    iterations: int
    seconds: float
    used: bool = Field(description="whether that plan was kept (certified and cheaper)")


class Solution(BaseModel):
    """A riskplan solution file."""

    model_config = ConfigDict(extra="allow", title="riskplan solution")

    status: Literal["solved", "infeasible", "solver_failed"]
    solver_status: str
    controls: dict[str, list[float | None]] = Field(description="per control, T numbers for k = 0..T-1")
    objective: float | None
    bound: str = Field(description="the problem's default bound: vp, cantelli or moments")
    risk_bounds: RiskBounds
    nlp: NlpSize
    iterations: int
    timings_s: Timings
    problem_sha256: str
    riskplan_version: str
    min_risk: MinRisk | None = None
    problem: str | None = None
    message: str | None = None
    certification: dict[str, str] | None = None
    method: Literal["moments", "gaussian", "scenario"] = Field(
        "moments", description="moments: exact moments and a bound (certified); gaussian, scenario: baselines "
        "that certify nothing")
    certified: bool = Field(False, description="whether every risk is certified for the true system")
    scenarios: int | None = Field(None, description="the scenario method's number of samples")
    warnings: list[str] = Field(default_factory=list, description="what the user should know about this plan")
    notes: list[str] = Field(default_factory=list, description="what the compiler chose and why (the order "
                             "order: auto took)")
    starts: list[StartOutcome] | None = Field(None, description="every start of the main solve")
    start: int | None = Field(None, description="the index of the start whose plan was kept")
    full_certificate: FullCertificate | None = Field(
        None, description="bound: moments: the solve again from the plan with the full certificate "
        "g = A^2 + B^2, g - 1 = C^2 + D^2 - q (E^2 + F^2) where the one-square one fell short")
    coarse: CoarsePlan | None = Field(None, description="on a horizon of 40 steps or more: the plan of the same "
                                      "problem in 10 steps that started the fine solve")
    low_order: LowOrderPlan | None = Field(
        None, description="bound: moments above two moments where a start failed: the plan with every order capped "
        "at 4 (at 2 where none was above 4), from which the full orders were solved once more (one more start)")
    more_moments: MoreMoments | None = Field(
        None, description="order auto took two moments of q (its moment budget) and certified no plan: the "
        "problem solved once more with four, where its closure carries at most 500 moments")
    handover: HandoverPlan | None = Field(
        None, description="--transcription multiple where it certified no start: single shooting from the same "
        "starts decided")
    certificates: dict[str, Any] | None = Field(
        None, description="per constraint with bound: moments, per step: the polynomial g (coefficients of "
        "q^0..q^order) with g >= 0 and g >= 1 on q <= 0, the moments E[q^j] and their error estimate; "
        "Prob(q <= 0) <= sum_j g_j E[q^j] + sum_j |g_j| error_j, the certified bound")
    bound_check: dict[str, Any] | None = Field(
        None, description="per constraint: the bound re-evaluated at the returned controls (value), its "
        "error estimate, and the bound with the error (upper) that decides 'certified'")


def _finite(value: float | None) -> float | None:
    if value is None or not math.isfinite(value):
        return None
    return float(value)


def certification(constraints: list[Any], solved: bool) -> dict[str, str]:
    out = {}
    for c in constraints:
        if not solved:
            out[c.name] = "not certified"
        else:
            out[c.name] = get_bound(c.bound).certification
    return out


def solution_document(problem: Any, system: Any, result: Any, timings: dict[str, float]) -> dict[str, Any]:
    controls = {c["name"]: [_finite(v) for v in result.controls[:, i]]
                for i, c in enumerate(system.controls)}
    bounds = result.risk_bounds
    doc = Solution(
        status=result.status,
        solver_status=result.solver_status,
        controls=controls,
        objective=_finite(result.objective),
        bound=problem.bound,
        risk_bounds=RiskBounds(
            obstacles={k: [float(min(max(x, 0.0), 1.0)) for x in v] for k, v in bounds["obstacles"].items()},
            goal=_finite(bounds.get("goal")),
            mission=_finite(bounds.get("mission")),
        ),
        nlp=NlpSize(variables=result.variables, constraints=result.constraints,
                    transcription=result.transcription),
        iterations=result.iterations,
        timings_s=Timings(**timings),
        problem_sha256=problem.sha256,
        riskplan_version=__version__,
        problem=problem.name,
        message=result.message,
        certification=certification(problem.constraints, result.status == Status.SOLVED),
        certified=result.status == Status.SOLVED,
    ).model_dump(exclude_none=True)
    doc["objective"] = _finite(result.objective)  # required, null when there is none (a phase-1 failure)
    doc["nlp"]["moments"] = system.size
    if getattr(result, "starts", None):
        doc["starts"] = [StartOutcome(**s).model_dump(exclude={"constraints_hold"} if "constraints_hold" not in s
                                                      else set()) for s in result.starts]
        doc["start"] = result.start
    if getattr(result, "bound_check", None):
        doc["bound_check"] = result.bound_check
    if getattr(result, "certificates", None):
        doc["certificates"] = result.certificates
    if getattr(result, "full_certificate", None):
        doc["full_certificate"] = FullCertificate(**result.full_certificate).model_dump()
    if result.phase1:
        doc["phase1"] = {k: _finite(v) if isinstance(v, float) else v for k, v in result.phase1.items()}
    return doc
