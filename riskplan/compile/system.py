"""The moment compiler: closure, exact noise and initial moments,
constraint rows and cost, producing a :class:`~riskplan.compile.model.CompiledSystem`."""

from __future__ import annotations

import contextlib
import functools
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from riskplan.compile.augment import Augmenter, augment_dynamics, build_updates, centre, reference_inputs
from riskplan.compile.centre import recentred, shift_pattern
from riskplan.compile.closure import Closure, downward_closure, grevlex
from riskplan.compile.finite import check_finite, order_note, parameters_allow, undefined_error
from riskplan.compile.groups import shared_polynomials
from riskplan.compile.model import (
    FIXED_SPREAD_BUDGET,
    MOMENT_BUDGET,
    CompiledSystem,
    ConstraintRows,
    Monomial,
)
from riskplan.compile.poly import CoefficientOverflow, Poly
from riskplan.compile.spread import fixed_spread, moments_read
from riskplan.distributions import MomentAccuracyError, MomentUndefined
from riskplan.errors import InputError, Location
from riskplan.spec.problem import Problem, Scene

DEFAULT_MAX_BASIS = 4000
AUTO_ORDERS = (8, 6, 4, 2)


# --- compilation -------------------------------------------------------------------------


def _expect_parameters(problem: Scene, aug: Augmenter, poly: Poly) -> Poly:
    """E over the parameters (drawn once, independent of the state)."""
    space = aug.space
    exps = poly.exponents()
    coefs = poly.coefs.copy()
    for name, dist in problem.parameters.items():
        col = space.index(name)
        powers = exps[:, col]
        if powers.any():
            moments = np.array([dist.raw_moment(int(p)) for p in range(int(powers.max()) + 1)])
            coefs = coefs * moments[powers]
            exps[:, col] = 0
    return Poly(space, space.pack(exps), coefs, degree=poly.degree)


def compile_problem(problem: Problem, max_basis: int = DEFAULT_MAX_BASIS, pythagorean: bool = True,
                    extra_monomials: list[dict[str, int]] | None = None) -> CompiledSystem:
    """Compile a planning problem into its exact moment system.

    ``pythagorean=False`` keeps sin^2 of angle states instead of rewriting it as 1 - cos^2
    (for comparison with the paper's Example 3); ``extra_monomials`` asks for more moments
    to be carried, as {augmented variable: power}."""
    with _overflow_is_input_error(problem):
        return _compile(problem, max_basis, pythagorean, extra_monomials)


@contextlib.contextmanager
def _overflow_is_input_error(problem: Scene):
    try:
        yield
    except (CoefficientOverflow, OverflowError):
        raise InputError(
            "the moment system's coefficients overflow (Inf or NaN): numbers in the file are too "
            "large for floating point once powers and products are expanded",
            Location(problem.file),
            "rescale the states or parameters so that their values are moderate",
        ) from None
    except MomentAccuracyError as exc:
        raise InputError(
            f"{exc}: the exact moments of this noise inside sin/cos are out of reach",
            Location(problem.file, "noise"),
            "use a smaller sigma, or a distribution with a closed-form characteristic function "
            "(normal, gamma, laplace)",
        ) from None
    except MomentUndefined as exc:
        raise undefined_error(problem, exc) from None


@dataclass
class _Parsed:
    """The problem's expressions rewritten over the augmented state, and the closure's seeds."""

    aug: Augmenter
    updates: dict[str, Poly]
    seeds: list[Monomial]
    stage_cost: Poly | None
    #: per constraint, the moments E[q^j] needs at each order above 2 (what ``auto`` may raise to)
    needs: dict[str, Callable[[int], list[Monomial]]]
    #: per constraint, each parameter's degree in q (E[q^j] needs its moments to j times that)
    parameter_degrees: dict[str, dict[str, int]]


def _orders(problem: Problem, auto: int) -> dict[str, int]:
    """Each constraint's number of moments of q: 2 for the two-moment bounds, the file's
    order for the moments bound, ``auto`` where it says auto."""
    return {c.name: (2 if c.bound != "moments" else auto if c.order == "auto" else int(c.order))
            for c in problem.constraints}


def _closed(problem: Problem, max_basis: int, pythagorean: bool, extra_monomials: list[dict[str, int]] | None):
    """The parsed problem, its orders, its closure and the accuracy of the noise moments it
    used, at the highest automatic order within
    ``MOMENT_BUDGET`` moments where a moments bound says ``order: auto``; where the controls
    move only the means, within ``FIXED_SPREAD_BUDGET`` moments of which the chance rows read
    at most ``MOMENT_BUDGET``."""
    has_auto = any(c.bound == "moments" and c.order == "auto" for c in problem.constraints)
    attempts = AUTO_ORDERS if has_auto else AUTO_ORDERS[:1]
    refused: tuple[int, MomentUndefined | str] | None = None   # the last order refused, and why
    for i, auto in enumerate(attempts):
        orders = _orders(problem, auto)
        parsed = _parse(problem, pythagorean, extra_monomials, orders)
        last = i == len(attempts) - 1
        budget = MOMENT_BUDGET
        if fixed_spread(parsed.aug, parsed.updates):
            if not last and moments_read(parsed.needs, orders) > MOMENT_BUDGET:
                refused = (auto, f"more than {MOMENT_BUDGET} moments read by its chance rows, order auto's budget "
                                 f"(order: {auto} in the file carries them)")
                continue
            budget = FIXED_SPREAD_BUDGET
        closer = Closure(parsed.aug, parsed.updates, max_basis if last else min(max_basis, budget))
        try:  # a basis over the budget, or an infinite moment: the next lower order
            closure = closer.run(parsed.seeds)
            check_finite(problem, parsed.aug.aug_names, closure[0], orders, parsed.parameter_degrees)
        except (InputError, MomentUndefined) as exc:
            if last:
                raise
            refused = (auto, exc if isinstance(exc, MomentUndefined) else
                       f"more than {budget} moments, order auto's budget (order: {auto} in the file carries them)")
            continue
        trig = _trig_power(parsed.aug.aug_names, closure[0])
        if trig <= MAX_TRIG_POWER or max(orders.values()) <= 2:
            raised = _raised(problem, orders, parsed, closure[0])
            notes = [order_note(problem, refused[0], refused[1], raised)] if refused else []
            return parsed, raised, closure, closer.moment_accuracy, notes
        refused = (auto, f"moments of sin/cos of an angle state to power {trig}, past {MAX_TRIG_POWER}")
        if last or not has_auto:
            raise InputError(
                f"the moments bound of this order needs moments of sin/cos of an angle state up to power {trig}, "
                f"whose transition loses accuracy past power {MAX_TRIG_POWER} (sin^2 = 1 - cos^2 cancels)",
                Location(problem.file), "use a lower order (or order: auto, which stays within it)")
    raise AssertionError("unreachable")


def _raised(problem: Problem, orders: dict[str, int], parsed: _Parsed, basis: list[Monomial]) -> dict[str, int]:
    """Each ``order: auto`` constraint at the highest order whose E[q^j] the closure already
    carries: the order that fits the budget is set by the constraint of highest degree (the
    blob's degree-5 E[q^4] needs moments of degree 20), and a disc's E[q^8] (degree 16) then
    costs no moment more."""
    if not any(o > 2 for o in orders.values()):
        return orders     # Cantelli's fallback: no E[q^j] rows beyond two in this closure
    carried = set(basis)
    raised = dict(orders)
    for c in problem.constraints:
        if c.bound != "moments" or c.order != "auto":
            continue
        for order in AUTO_ORDERS:
            if order <= raised[c.name]:
                break
            if (carried.issuperset(parsed.needs[c.name](order))
                    and parameters_allow(problem, parsed.parameter_degrees[c.name], order)):
                raised[c.name] = order
                break
    return raised


#: the highest power of an angle state's sin/cos that a higher-order moments bound may carry:
#: rewriting sin^2 as 1 - cos^2 cancels in the transition's coefficients (measured: E[cos(h)^10]
#: one step on, relative error 1e-9; E[cos(h)^19] 5e-3), beyond what the certification's
#: error estimate assumes of them
MAX_TRIG_POWER = 10


def _trig_power(names: list[str], basis: list[Monomial]) -> int:
    columns = [i for i, name in enumerate(names) if name.startswith(("cos(", "sin("))]
    return max((sum(m[i] for i in columns) for m in basis), default=0) if columns else 0


def _compile(problem: Problem, max_basis: int, pythagorean: bool,
             extra_monomials: list[dict[str, int]] | None) -> CompiledSystem:
    started = time.perf_counter()
    parsed, orders, closure, accuracy, notes = _closed(problem, max_basis, pythagorean, extra_monomials)
    t_parsed = time.perf_counter()
    aug = parsed.aug
    basis, features, transition = _sorted(*closure)
    index = {m: i for i, m in enumerate(basis)}
    stage_cost = _stage_cost(parsed, index, features)
    feature_list: list[Monomial] = [()] * len(features)
    for mono, i in features.items():
        feature_list[i] = mono
    groups = shared_polynomials(transition, len(basis), accuracy)
    done = time.perf_counter()
    template = CompiledSystem(
        name=problem.name,
        sha256=problem.sha256,
        steps=problem.steps,
        dt=problem.dt,
        states=list(problem.states),
        angle_states=list(aug.atoms.angle_states),
        aug_vars=list(aug.aug_names),
        basis=basis,
        controls=[{"name": c.name, "low": c.low, "high": c.high, "guess": c.guess} for c in problem.controls],
        atoms=list(aug.known_trees),
        atom_names=list(aug.known_names),
        features=feature_list,
        transition=transition,
        m0=np.zeros(len(basis)),
        constraints=_constraint_rows(problem, len(basis), orders),
        stage_cost=stage_cost,
        terminal_cost=np.zeros(len(basis)),
        report=_state_moments(problem, aug, index),
        nominal=_nominal(problem),
        timings={"augment": t_parsed - started, "closure": done - t_parsed},
        shifted=list(aug.shifted),
        known_inputs=["t"] + reference_inputs(aug.shifted),
        parameters=dict(problem.parameters),
        initial=dict(problem.initial),
        terminal_tree=problem.cost_terminal.tree if problem.cost_terminal else None,
        shift_pattern=shift_pattern(basis, [aug.aug_names.index(x) for x in aug.shifted]),
        moment_accuracy=accuracy,
        mission_risk=problem.mission_risk,
        fixed_spread=fixed_spread(aug, parsed.updates),
        notes=notes,
        groups=groups,
    )
    return recentred(template, template.guess_controls())


def _parse(problem: Problem, pythagorean: bool, extra_monomials: list[dict[str, int]] | None,
           orders: dict[str, int]) -> _Parsed:
    """Rewrites dynamics, constraints and cost over the augmented state and collects the seeds:
    every state's first two moments, the moments that the constraints' E[q^j] (j up to each
    one's order) and the cost need, and the requested extra monomials."""
    aug = Augmenter(problem)
    rewritten = augment_dynamics(aug)
    constraint_exprs = []
    for c in problem.constraints:
        expr = aug.rewrite(aug.sympify(c.p), "constraint", c.p)
        constraint_exprs.append((c, -expr if c.kind == "goal" else expr))
    stage = (aug.rewrite(aug.sympify(problem.cost_stage), "cost", problem.cost_stage)
             if problem.cost_stage else None)
    terminal = (aug.rewrite(aug.sympify(problem.cost_terminal), "cost", problem.cost_terminal)
                if problem.cost_terminal else None)
    aug.build_space()
    if not pythagorean:
        state_pairs = {(aug.space.index(c), aug.space.index(s)) for c, s in aug.pairs_state}
        aug.pairs = [p for p in aug.pairs if p not in state_pairs]
    updates = build_updates(aug, rewritten)
    n_aug = len(aug.aug_names)

    def monomial(powers: dict[str, int]) -> Monomial:
        mono = [0] * n_aug
        for name, power in powers.items():
            mono[aug.aug_names.index(name)] = int(power)
        return tuple(mono)

    seeds = [monomial({})] + [monomial({s: p}) for s in problem.states for p in (1, 2)]
    seeds += [monomial(extra) for extra in extra_monomials or []]
    shifted_cols = [aug.aug_names.index(x) for x in aug.shifted]

    def seeds_of(poly: Poly) -> list[Monomial]:
        # centred at a reference, a monomial brings every lower power of the shifted states
        return downward_closure([tuple(int(e) for e in row) for row in poly.exponents()[:, :n_aug]],
                                shifted_cols)

    needs: dict[str, Callable[[int], list[Monomial]]] = {}
    degrees: dict[str, dict[str, int]] = {}
    for c, expr in constraint_exprs:
        q = aug.to_poly(expr, c.p)
        exponents = q.exponents()
        degrees[c.name] = {p: int(exponents[:, aug.space.index(p)].max(initial=0)) for p in problem.parameters}
        seeds += seeds_of(_expect_parameters(problem, aug, q * q))
        seeds += seeds_of(_expect_parameters(problem, aug, q))
        # E[q^j]: within the j-fold sums of q's monomials (no expansion needed)
        needs[c.name] = functools.partial(_power_needs, q.exponents()[:, :n_aug], shifted_cols)
        if orders[c.name] > 2:
            seeds += needs[c.name](orders[c.name])
    stage_cost = None
    if stage is not None and problem.cost_stage is not None:
        stage_cost = aug.to_poly(centre(aug, stage), problem.cost_stage)
        seeds += seeds_of(stage_cost)
    if terminal is not None and problem.cost_terminal is not None:
        seeds += seeds_of(aug.to_poly(terminal, problem.cost_terminal))
    return _Parsed(aug, updates, seeds, stage_cost, needs, degrees)


def _power_needs(support: np.ndarray, shifted_cols: list[int], order: int) -> list[Monomial]:
    return downward_closure(_power_support(support, order), shifted_cols)


def _power_support(support: np.ndarray, power: int) -> list[Monomial]:
    """Every monomial of q^power given q's monomials (rows of exponents): the power-fold sums."""
    base = {tuple(int(e) for e in row) for row in support}
    out = set(base)
    for _ in range(power - 1):
        out = {tuple(a + b for a, b in zip(m, n)) for m in out for n in base}
    return list(out)


def _sorted(basis: list[Monomial], features: dict[Monomial, int], transition: dict[str, np.ndarray]):
    """The basis in graded reverse lexicographic order (readable output), the transition renumbered."""
    order = sorted(range(len(basis)), key=lambda i: grevlex(basis[i]))
    remap = np.empty(len(basis), dtype=np.int64)
    remap[order] = np.arange(len(basis))
    transition = dict(transition, rows=remap[transition["rows"]], cols=remap[transition["cols"]])
    return [basis[i] for i in order], features, transition


def _constraint_rows(problem: Problem, n_basis: int, orders: dict[str, int]) -> list[ConstraintRows]:
    """Each constraint's steps; the rows themselves depend on the reference and are filled when
    the system is bound to one."""
    out = []
    for c in problem.constraints:
        steps = list(range(1, problem.steps + 1)) if c.kind == "obstacle" else [problem.steps]
        empty = np.zeros((len(steps), n_basis))
        out.append(ConstraintRows(
            name=c.name, kind=c.kind, bound=c.bound, risk=c.risk, steps=steps, mean=empty,
            second=empty, text=c.p.text, tree=c.p.tree, sign=-1.0 if c.kind == "goal" else 1.0,
            order=orders[c.name],
        ))
    return out


def _stage_cost(parsed: _Parsed, index: dict[Monomial, int], features: dict[Monomial, int]) -> dict:
    """The stage cost as triplets (basis column, known-input feature, coefficient); new feature
    monomials are added to ``features``."""
    if parsed.stage_cost is None:
        return {"cols": np.zeros(0, dtype=np.int64), "feats": np.zeros(0, dtype=np.int64), "coefs": np.zeros(0)}
    n_aug, n_known = len(parsed.aug.aug_names), len(parsed.aug.known_names)
    exps = parsed.stage_cost.exponents()
    cols = [index[tuple(int(e) for e in row)] for row in exps[:, :n_aug]]
    feats = [features.setdefault(tuple(int(e) for e in row), len(features))
             for row in exps[:, n_aug:n_aug + n_known]]
    return {"cols": np.array(cols, dtype=np.int64), "feats": np.array(feats, dtype=np.int64),
            "coefs": np.array(parsed.stage_cost.coefs, dtype=float)}


def _state_moments(problem: Problem, aug: Augmenter, index: dict[Monomial, int]) -> dict[str, tuple[int, int]]:
    """Where each state's first and second moments sit in the basis."""
    def unit(state: str, power: int) -> Monomial:
        return tuple(power if name == state else 0 for name in aug.aug_names)

    return {state: (index[unit(state, 1)], index[unit(state, 2)]) for state in problem.states}


def _nominal(problem: Problem) -> dict:
    """What the deterministic twin needs: the dynamics and every random quantity's mean."""
    return {
        "dynamics": {s: problem.dynamics[s].tree for s in problem.states},
        "initial": {s: problem.initial[s].mean for s in problem.states},
        "noise": {w: d.mean for w, d in problem.noise.items()},
        "parameters": {p: d.mean for p, d in problem.parameters.items()},
        "goal": problem.goal.p.tree if problem.goal is not None else None,
    }
