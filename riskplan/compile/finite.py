"""Moments that exist: heavy-tailed distributions (Student t) have infinite moments from
some order on, and the moment system must not carry one.

The closure asks for the noise's moments as it expands the dynamics (and stops with
:class:`~riskplan.moments.MomentUndefined` at an infinite one); the initial states' moments
are those of the basis, and the parameters' those of each constraint's E[q^j], j up to its
order. ``order: auto`` then tries the next lower order; a fixed order or two moments say
which moment is missing and what to do.
"""

from __future__ import annotations

from typing import Any

from riskplan.errors import InputError, Location
from riskplan.moments import MomentUndefined

#: how a message names a distribution of each section of the file
ROLE_WORDS = {"noise": "noise", "initial": "initial state", "parameters": "parameter"}


def parameter_power(degree: int, order: int) -> int:
    """The highest power of a parameter of ``degree`` in q that E[q^j], j <= order, needs."""
    return degree * max(order, 2)


def check_finite(problem: Any, aug_names: list[str], basis: list[tuple[int, ...]], orders: dict[str, int],
                 parameter_degrees: dict[str, dict[str, int]]) -> None:
    """Raise MomentUndefined where the basis needs an infinite moment of an initial state,
    or a constraint at its order an infinite moment of a parameter."""
    for s in problem.states:
        dist = problem.initial[s]
        if dist.moment_limit is None:
            continue
        col = aug_names.index(s)
        power = max((m[col] for m in basis), default=0)
        if power >= dist.moment_limit:
            raise MomentUndefined(dist, power)
    for c in problem.constraints:
        missing = _infinite_parameter_moment(problem, parameter_degrees[c.name], orders[c.name])
        if missing is not None:
            raise missing


def parameters_allow(problem: Any, parameter_degrees: dict[str, int], order: int) -> bool:
    """Whether every parameter of a constraint (its degrees in q) has the moments ``order`` needs."""
    return _infinite_parameter_moment(problem, parameter_degrees, order) is None


def _infinite_parameter_moment(problem: Any, parameter_degrees: dict[str, int], order: int) -> MomentUndefined | None:
    """The first infinite moment of a parameter that a constraint (its parameters' degrees in q)
    needs at ``order``, or None."""
    for name, degree in parameter_degrees.items():
        dist, power = problem.parameters[name], parameter_power(degree, order)
        if dist.moment_limit is not None and power >= dist.moment_limit:
            return MomentUndefined(dist, power)
    return None


def undefined_error(problem: Any, exc: MomentUndefined) -> InputError:
    """The input error for an infinite moment: which distribution, which moment, what to do."""
    role, name = _owner(problem, exc.dist)
    limit = exc.dist.moment_limit
    fixed = [c.name for c in problem.constraints if c.bound == "moments" and c.order != "auto" and int(c.order) > 2]
    if fixed:
        hint = (f"lower the moments bound's order on {', '.join(fixed)} (order: auto takes the highest order "
                f"whose moments exist), or use a distribution whose moments of order {exc.power} are finite")
    else:
        hint = (f"no bound from E[q] and E[q^2] exists here: use a distribution whose moments of order "
                f"{exc.power} are finite" + (f" (student_t with df > {exc.power})" if limit is not None else ""))
    what = f"{ROLE_WORDS[role]} '{name}'" if name else "a distribution"
    document = getattr(problem, "document", None)
    location = document.locate((role, name)) if name and document is not None else Location(problem.file)
    return InputError(
        f"{what} is {exc.dist.describe()}, whose moments of order {limit} and above are infinite, and the "
        f"moment system needs E[{name or 'w'}^{exc.power}]", location, hint)


def order_note(problem: Any, refused: int, why: MomentUndefined | str, orders: dict[str, int]) -> str:
    """Why ``order: auto`` took fewer moments of q: the next order up needed an infinite
    moment, or more moments than its budget (``why`` says which)."""
    taken = ", ".join(f"{c.name} {orders[c.name]}" for c in problem.constraints
                      if c.bound == "moments" and c.order == "auto")
    if isinstance(why, MomentUndefined):
        role, name = _owner(problem, why.dist)
        why = f"E[{name}^{why.power}], infinite for {ROLE_WORDS[role]} '{name}' ({why.dist.describe()})"
    return f"order auto took {taken} moments of q: order {refused} needs {why}"


def _owner(problem: Any, dist: Any) -> tuple[str, str | None]:
    """The file's section and name of ``dist`` (or of the mixture it is a component of)."""
    for role in ("noise", "initial", "parameters"):
        for name, d in getattr(problem, role).items():
            if d is dist or any(c is dist for c in getattr(d, "components", ())):
                return role, name
    for role in ("noise", "initial", "parameters"):
        for name, d in getattr(problem, role).items():
            if d == dist:
                return role, name
    return "noise", None
