"""Moments bounds above two moments: where a start fails, one more from a lower order's plan.

The best bound from more moments of q is never above the one from fewer (a distribution
with the higher moments has the lower ones too), and an order-4 one-square certificate is an
order-8 one with its higher coefficients 0: the order-4 plan is feasible at order 8. The
order-8 NLP (its rows are degree-8 polynomials in q's normalized moments) converges from the
steered starts less surely than the order-4 one. On tests/assets/moments/moving_bimodal.yaml
(a map frame, an obstacle moving across the path, a U-shaped initial spread) at order 6 the
start on the cheaper side ran out of its 300 iterations, and the plan kept cost 20.668,
more than order 4's 19.156; at order 8 one start failed and the other took 604 iterations.

So when a start fails at the full orders, the problem is solved again with every order
capped at four (with the same starts: they are cheap there, and as any problem is: where one
of them fails, with one more from the two-moment plan), and the full orders once more
from that plan, near it (moving_bimodal: 62 iterations at order 6, to 17.705; 46 at order
8, to 17.291). Without the order-4 problem's own two-moment start, its plan there was (on one
machine; IPOPT's path through a failed start differs between machines) the 22.650 of the one
start it certified, and the order-6 plan from it cost 20.668: more than order 4's 19.156. The
cheaper certified plan is kept. As a replacement
for the usual starts it was worse elsewhere: underwater_feasible with the moments bound went
from the order-4 plan to 19.319 where its usual start finds 19.248, so it is only one more
start, and only where a usual one failed (no time is added where none fails).

Where no order is above four, the lower plan is the one with two moments (Cantelli's rows):
a double integrator's order-4 NLP (tests/assets/homotopy/integrator_post.yaml, whose default
bound carries four moments of q) lost both starts when they were cut at three iterations,
as the order-8 ones of moving_bimodal were, and its two-moment plan converges from anywhere.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from riskplan.status import Status

#: the iterations of the start from the lower orders' plan where a usual start is certified
#: already: it is then a chance at a cheaper side, and from near a plan it converged within
#: tens of iterations where it converged (moving_bimodal: 44-74); aerial at obstacle risk
#: 0.05, three of four starts certified, ran its two-moment plan's start 300 iterations (8.7 s)
#: without certifying it
BESIDE_CERTIFIED = 150

#: the orders the first solve is capped at (where every order is at most this already: two,
#: whose rows are Cantelli's)
FIRST_ORDER = 4

#: where the full orders (above ``FIRST_ORDER``) carry more moments than this, the problem is
#: solved at order 4 first and the full orders from that plan; the usual starts at the full
#: orders only where it is not certified there. aerial.yaml at ``--order 8`` (833 moments):
#: of its four steered starts two ran out of 300 iterations, two took 261 and 345 (0.13 s an
#: iteration), 238 s in all; from the order-4 plan (its four starts 2.7 s) the full orders
#: converged in 65 iterations to the same plan, 135.885. underwater_feasible at ``--order 8``
#: (861 moments): the same plan, 19.248, from its one usual start (44 iterations) or from the
#: order-4 plan (49). Below it the usual starts go first: there a start at the full orders is
#: cheap, and each explores its own way round at the orders that certify the plan
FIRST_LOWER_ABOVE = 500


def lower_first(system: Any, cap: int) -> bool:
    """Whether the lower orders (capped at ``cap``) are solved before the full orders' usual
    starts: a cap of four below orders carrying more than ``FIRST_LOWER_ABOVE`` moments."""
    return cap == FIRST_ORDER and system.size > FIRST_LOWER_ABOVE


@dataclass
class LowOrderStart:
    order: int
    status: Status
    objective: float
    seconds: float
    controls: np.ndarray | None   # the plan (T, n_controls); None if not solved
    starts: list[dict[str, Any]] = field(default_factory=list)
    used: bool = False            # the plan kept at the full orders came from this start
    first: bool = False           # solved before the full orders' usual starts (``lower_first``)
    as_is: bool = False           # ... and is this plan itself, certified at the full orders
    solver_status: str = ""       # IPOPT's, of the solve that found this plan
    #: the constraints the full orders' solve from this plan bounded with the full certificate
    #: from its start (see :func:`full_from_the_start`)
    full: list[str] = field(default_factory=list)

    @property
    def label(self) -> str:
        return f"order-{self.order} plan"

    def combined(self, usual: Any, again: Any) -> Any:
        """The planner's result from the ``usual`` starts and the one from this plan (``again``),
        with every start in one list and both runs' timings added: the cheaper certified plan
        is kept (``usual`` on ties)."""
        self.used = again.status is Status.SOLVED and (usual.status is not Status.SOLVED
                                                       or again.objective < usual.objective)
        kept = again if self.used else usual
        kept.timings = summed_timings(kept, usual if kept is again else again)
        index = kept.start if kept is usual else len(usual.starts)
        kept.starts = list(usual.starts) + [dict(s, index=len(usual.starts)) for s in again.starts[:1]]
        kept.start = index
        return kept

    def kept_as_is(self, system: Any, result: Any) -> Any | None:
        """This plan as the result, where the full orders certify it as it is and no start
        (this plan's included) certified a plan there, or only costlier ones; else None. A
        certified lower-order plan is always feasible at the full orders (their best bound is
        never above the lower ones'), but IPOPT can still leave it: a 60-step unicycle slalom
        at ``--order 4`` (283 moments) ran its usual starts and its two-moment plan's 1000 and
        300 iterations without converging (262 s, exit 4) while that plan, 73.160, certifies
        with four moments (post bounds 0.009996 against 0.01). So the full orders never end
        costlier than the lower ones, or failed where those certify a plan."""
        from riskplan.solve.certify import certify

        solved = result.status is Status.SOLVED
        if self.controls is None or (solved and not result.objective > self.objective):
            return None
        started = time.perf_counter()
        cert = certify(system, self.controls)
        timings = dict(result.timings, certify=result.timings.get("certify", 0.0) + time.perf_counter() - started)
        if not cert.certified:
            result.timings = timings
            return None
        self.used = self.as_is = True
        why = (f"it costs less than the plan certified there, {result.objective:.6g}" if solved else
               "IPOPT converged at the full orders from no start, this plan's included")
        return dataclasses.replace(
            result, status=Status.SOLVED, solver_status=self.solver_status, controls=self.controls,
            objective=self.objective, risk_bounds=cert.risk_bounds(), violations=[], system=cert.system,
            bound_check=cert.to_json(), certificates=cert.certificates_json(), timings=timings,
            start=len(result.starts) - 1, full_certificate=None,
            message=(f"solved: every chance constraint is certified by the bound, at the plan of the order-"
                     f"{self.order} problem, which the full orders certify as it is ({why})"))

    def to_json(self) -> dict[str, Any]:
        return {"order": self.order, "status": str(self.status),
                "objective": float(self.objective) if np.isfinite(self.objective) else None,
                "seconds": self.seconds, "starts": self.starts, "used": self.used, "as_is": self.as_is,
                "first": self.first, "full": self.full}


def lowered(problem: Any, system: Any) -> tuple[Any, int] | None:
    """``problem`` with every moments bound at most of order ``FIRST_ORDER`` (the orders
    ``auto`` resolved to in the compiled ``system``), or of order 2 where none is higher than
    ``FIRST_ORDER``, and that cap; None if every order is 2 already."""
    orders = {c.name: c.order for c in system.constraints if c.bound == "moments"}
    if not orders or max(orders.values()) <= 2:
        return None
    cap = FIRST_ORDER if max(orders.values()) > FIRST_ORDER else 2

    def capped(c: Any) -> Any:
        return dataclasses.replace(c, order=min(orders[c.name], cap)) if c.name in orders else c

    return problem.with_constraints(capped), cap


def full_from_the_start(system: Any, controls: np.ndarray, cap: int) -> frozenset[int]:
    """The moments-bound constraints (indices) to bound with the full certificate from the
    start of the solve at the full orders from the plan at ``cap`` moments (``controls``): those
    binding there (the bound from ``cap`` moments at least NEAR_RISK of the risk at some step)
    where at the full orders the best bound falls short of the one-square one
    (:func:`riskplan.solve.refine.falls_short`: the test after a solve would give them the
    full certificate and solve again). underwater_feasible at ``--order 8``: its goal, one
    solve of 10 iterations to 19.2482 where the one-square solve took 14 and the full
    certificate's after it 10 more."""
    from riskplan.bounds import moments as mb
    from riskplan.compile.centre import recentred
    from riskplan.solve.certify import certify
    from riskplan.solve.refine import NEAR_RISK, falls_short

    out = set()
    # about the plan's own twin, where the solve from it is built (in the system's own
    # coordinates first, certify judged them and went there: twice the work)
    for ci, c in enumerate(certify(recentred(system, controls), controls).constraints):
        for r, certificate in enumerate(c.certificates or []):
            if certificate is None or len(certificate.moments) != c.order + 1:
                continue   # fewer moments used than the order: no full certificate (falls_short)
            capped = mb.best_bound(certificate.moments[: cap + 1])
            one_square = mb.one_square_coefficients(mb.normalized(certificate.moments)[0])[1]
            if capped >= NEAR_RISK * c.risk and falls_short(c, r, one_square):
                out.add(ci)
                break
    return frozenset(out)


def full_orders_from(system: Any, low: LowOrderStart, run: Callable[..., Any], say: Callable[[str], None]) -> Any:
    """The full orders solved from the lower orders' plan (``run(full=...)`` -> the planner's
    result): with the full certificate from the start where the one-square one would fall
    short (:func:`full_from_the_start`), and where that is not certified, once more with the
    one-square certificates alone."""
    assert low.controls is not None, "a lower orders' plan"
    full = full_from_the_start(system, low.controls, low.order)
    again = run(full=full)
    low.full = [system.constraints[ci].name for ci in sorted(full)]
    if full and again.status is not Status.SOLVED:
        say("the plan with full certificates from the start is not certified: once more with one-square ones")
        low.full, first = [], again
        again = run()
        again.timings = summed_timings(again, first)   # both solves' time counted
    return again


def summed_timings(a: Any, b: Any) -> dict[str, float]:
    """Two planner results' timings added stage by stage."""
    return {key: a.timings.get(key, 0.0) + b.timings.get(key, 0.0) for key in {**a.timings, **b.timings}}


def low_order_start(lower: tuple[Any, int], solve_low: Callable[[Any], Any],
                    say: Callable[[str], None], first: bool = False) -> LowOrderStart:
    """Solve the ``lowered`` problem with ``solve_low`` (problem -> planner result), ``first``
    (before the full orders' usual starts) or not. Unless that plan is certified, the
    returned start has no controls."""
    problem, cap = lower
    say(f"moments bound: planning with at most {cap} moments" + (" first" if first else ""))
    started = time.perf_counter()
    result = solve_low(problem)
    solved = result.status is Status.SOLVED
    return LowOrderStart(cap, result.status, result.objective, time.perf_counter() - started,
                         np.array(result.controls, dtype=float) if solved else None, list(result.starts or []),
                         solver_status=result.solver_status, first=first)


#: where order auto's moments of q certify no plan, the next order is tried if the closure
#: there carries at most this many moments (twice the automatic budget)
MORE_MOMENTS_BUDGET = 500


@dataclass
class MoreMoments:
    """The solve once more with the next order (``took`` -> ``order``: 2 -> 4, 4 -> 6, 6 -> 8)
    where the moments of q order auto took certified no plan."""

    order: int
    moments: int | None          # the closure's size; None where it exceeds the budget
    status: Status | None        # None where it was not solved (over the budget)
    objective: float | None
    seconds: float
    used: bool = False           # the plan kept is this solve's
    took: int = 2                # the order auto took

    def note(self) -> str:
        """What the failed message adds where the next order was tried and certified no plan."""
        took = "two" if self.took == 2 else str(self.took)
        return (f"; order auto took {took} moments of q (its moment budget), and with {self.order} "
                f"({self.moments} moments) no plan is certified either ({self.status})")

    def to_json(self) -> dict[str, Any]:
        return {"order": self.order, "took": self.took, "moments": self.moments,
                "status": None if self.status is None else str(self.status), "objective": self.objective,
                "seconds": self.seconds, "used": self.used}


def with_more_moments(problem: Any, system: Any) -> tuple[Any, int, int] | None:
    """``problem`` with every ``order: auto`` constraint at the order it took or the next order
    above the lowest one taken, whichever is higher, where that lowest is below 8: (problem,
    lowest order taken, next order); None elsewhere."""
    asked = {c.name for c in problem.constraints if c.bound == "moments" and c.order == "auto"}
    took = {c.name: c.order for c in system.constraints if c.name in asked}
    if not took or min(took.values()) >= 8:
        return None
    lowest = min(took.values())
    order = next(o for o in (4, 6, 8) if o > lowest)

    def raised(c: Any) -> Any:
        return dataclasses.replace(c, order=max(took[c.name], order)) if c.name in took else c

    return problem.with_constraints(raised), lowest, order


def more_moments(problem: Any, system: Any, compile_at: Callable[[Any, int], Any],
                 solve_at: Callable[[Any, Any], Any], say: Callable[[str], None]) -> tuple[MoreMoments, Any] | None:
    """Where the moments of q order auto took certify no plan: the problem with the next order,
    compiled within ``MORE_MOMENTS_BUDGET`` moments (``compile_at(problem, budget)``,
    InputError where it needs more) and solved as any problem is (``solve_at(problem,
    system)`` -> what the pipeline's solve returns). A unicycle's heading takes 55 moments at
    two and 283 at four, just over the automatic budget: a Dubins car through a gate of two
    uncertain posts is then certified (47.66; 8.6 s for the second compile and solve) where
    two moments certify nothing. A point through a bimodal balloon at a mission risk of 0.001
    (tests/assets/moments/drone_balloon.yaml) takes four (129 moments), which certify no plan;
    six (377) do. Returns (what happened, the solve's result or None), or None where auto
    took 8."""
    from riskplan.errors import InputError

    raised = with_more_moments(problem, system)
    if raised is None:
        return None
    higher_problem, took, order = raised
    started = time.perf_counter()
    say(f"order auto: {took} moments of q certify no plan; compiling the problem with {order}")
    try:
        higher = compile_at(higher_problem, MORE_MOMENTS_BUDGET)
    except InputError:
        return MoreMoments(order, None, None, None, time.perf_counter() - started, took=took), None
    solved = solve_at(higher_problem, higher)
    result = solved[0]
    objective = float(result.objective) if result.objective is not None and np.isfinite(result.objective) else None
    more = MoreMoments(order, higher.size, result.status, objective, time.perf_counter() - started,
                       used=result.status is Status.SOLVED, took=took)
    return more, (higher_problem, higher, solved)


def higher_order_hint(problem: Any, system: Any) -> str:
    """Where ``order: auto`` took fewer moments of q than the bound could use (the moment
    budget), what to ask for instead; "" elsewhere. A double integrator whose accelerations
    are scaled by noise (no fixed spread, so the general budget): two moments, exit 3 at
    risk 0.02, where ``--order 4`` (415 moments) certifies a plan."""
    asked = {c.name for c in problem.constraints if c.bound == "moments" and c.order == "auto"}
    took = [c.order for c in system.constraints if c.name in asked]
    if not took or min(took) >= 8:
        return ""
    more = next(o for o in (4, 6, 8) if o > min(took))
    return (f"; order auto took {min(took)} moments of q (the most within its moment budget): --order {more} "
            f"(more moments, a slower solve) may certify a plan")
