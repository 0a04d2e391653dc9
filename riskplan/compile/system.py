"""The moment compiler: closure, exact noise and initial moments,
constraint rows and cost, producing a :class:`~riskplan.compile.model.CompiledSystem`."""

from __future__ import annotations

import contextlib
import time

import numpy as np

from riskplan.compile.augment import (
    Augmenter,
    _noise_atom,
    augment_dynamics,
    build_updates,
    centre,
    reference_inputs,
)
from riskplan.compile.centre import recentred, shift_pattern
from riskplan.compile.model import CompiledSystem, ConstraintRows, Monomial, ParameterMoments
from riskplan.compile.poly import CoefficientOverflow, Poly, reduce_pythagorean
from riskplan.distributions import LOGNORMAL_TOLERANCE, LogNormal, MomentAccuracyError, trig_moment
from riskplan.errors import InputError, Location
from riskplan.spec.problem import Problem

DEFAULT_MAX_BASIS = 4000
MAX_ORDER = 60


# --- compilation -------------------------------------------------------------------------


class _Closure:
    """Finds the basis by substituting the dynamics into monomials until nothing new appears."""

    def __init__(self, aug: Augmenter, updates: dict[str, Poly], max_basis: int):
        self.aug = aug
        self.shifted_cols = [aug.aug_names.index(x) for x in aug.shifted]
        self.space = aug.space
        self.n_aug = len(aug.aug_names)
        self.n_known = len(aug.known_names)
        self.updates = [updates[name] for name in aug.aug_names]
        self.memo: dict[Monomial, Poly] = {(0,) * self.n_aug: Poly.constant(self.space, 1.0)}
        self.max_basis = max_basis
        self.noise_cols = list(range(self.n_aug + self.n_known, self.n_aug + self.n_known + len(aug.noise_names)))
        self.noise_groups = self._noise_groups()
        self.noise_cache: dict[Monomial, float] = {}

    def _noise_groups(self):
        groups = []
        names = self.aug.noise_names
        offset = self.n_aug + self.n_known
        for w, dist in self.aug.problem.noise.items():
            cols = {"power": offset + names.index(w), "trig": []}
            for f in self.aug.atoms.noise_freqs[w]:
                cols["trig"].append((f, offset + names.index(_noise_atom("cos", w, f)),
                                     offset + names.index(_noise_atom("sin", w, f))))
            groups.append((dist, cols))
        return groups

    def product(self, alpha: Monomial) -> Poly:
        if alpha in self.memo:
            return self.memo[alpha]
        i = max(j for j, e in enumerate(alpha) if e)
        prev = list(alpha)
        prev[i] -= 1
        poly = reduce_pythagorean(self.product(tuple(prev)) * self.updates[i], self.aug.pairs)
        self.memo[alpha] = poly
        return poly

    def expect_noise(self, poly: Poly) -> tuple[np.ndarray, np.ndarray]:
        exps = poly.exponents()
        coefs = poly.coefs.copy()
        if self.noise_cols:
            patterns, inverse = np.unique(exps[:, self.noise_cols], axis=0, return_inverse=True)
            values = np.array([self._noise_value(tuple(int(v) for v in row), row) for row in patterns])
            coefs = coefs * values[inverse.ravel()]
        return exps[:, : self.n_aug + self.n_known], coefs

    def _noise_value(self, key: Monomial, row: np.ndarray) -> float:
        if key in self.noise_cache:
            return self.noise_cache[key]
        value = 1.0
        base = self.n_aug + self.n_known
        for dist, cols in self.noise_groups:
            power = int(row[cols["power"] - base])
            trig = [(f, int(row[c - base]), int(row[s - base])) for f, c, s in cols["trig"]]
            if power == 0 and not any(a or b for _, a, b in trig):
                continue
            value *= trig_moment(dist, power, trig)
        self.noise_cache[key] = value
        return value

    def run(self, seeds: list[Monomial]):
        basis: list[Monomial] = []
        index: dict[Monomial, int] = {}
        queue: list[Monomial] = []

        def add(m: Monomial):
            # the basis is kept closed under lowering the power of a shifted state, so that
            # re-centring (a binomial map) stays within it
            pending = [m]
            while pending:
                mono = pending.pop()
                if mono in index:
                    continue
                index[mono] = len(basis)
                basis.append(mono)
                queue.append(mono)
                for c in self.shifted_cols:
                    if mono[c]:
                        lower = list(mono)
                        lower[c] -= 1
                        pending.append(tuple(lower))

        for m in sorted(set(seeds), key=grevlex):
            add(m)
        features: dict[Monomial, int] = {(0,) * self.n_known: 0}
        rows: list[np.ndarray] = []
        cols: list[np.ndarray] = []
        feats: list[np.ndarray] = []
        coefs: list[np.ndarray] = []
        position = 0
        while position < len(queue):
            alpha = queue[position]
            position += 1
            try:
                poly = self.product(alpha)
            except OverflowError:
                raise self._no_closure(basis) from None
            exps, values = self.expect_noise(poly)
            # terms that differed only in their noise factors now coincide: add them up
            combined, inverse = np.unique(exps, axis=0, return_inverse=True)
            values = np.bincount(inverse.ravel(), weights=values, minlength=len(combined))
            keep = np.abs(values) > 0
            combined, values = combined[keep], values[keep]
            states_u, states_inv = np.unique(combined[:, : self.n_aug], axis=0, return_inverse=True)
            known_u, known_inv = np.unique(combined[:, self.n_aug:], axis=0, return_inverse=True)
            state_index = np.empty(len(states_u), dtype=np.int64)
            for r, row in enumerate(states_u):
                sm = tuple(int(e) for e in row)
                add(sm)
                if len(basis) > self.max_basis or sum(sm) > MAX_ORDER:
                    raise self._no_closure(basis)
                state_index[r] = index[sm]
            feature_index = np.array([features.setdefault(tuple(int(e) for e in row), len(features))
                                      for row in known_u], dtype=np.int64)
            j_idx = state_index[states_inv.ravel()]
            f_idx = feature_index[known_inv.ravel()]
            rows.append(np.full(len(values), index[alpha], dtype=np.int64))
            cols.append(j_idx)
            feats.append(f_idx)
            coefs.append(values)
        return basis, features, {
            "rows": np.concatenate(rows) if rows else np.zeros(0, dtype=np.int64),
            "cols": np.concatenate(cols) if cols else np.zeros(0, dtype=np.int64),
            "feats": np.concatenate(feats) if feats else np.zeros(0, dtype=np.int64),
            "coefs": np.concatenate(coefs) if coefs else np.zeros(0),
        }

    def _no_closure(self, basis: list[Monomial]) -> InputError:
        arr = np.array(basis)
        growth = arr.max(axis=0)
        worst = int(np.argmax(growth))
        name = self.aug.aug_names[worst]
        state = name[4:-1] if name.startswith(("cos(", "sin(")) else name
        source = self.aug.problem.dynamics.get(state)
        return InputError(
            f"the moment basis does not close (past {len(basis)} moments or order {MAX_ORDER}; powers "
            f"of '{name}' reached {int(growth[worst])}): substituting the dynamics of '{state}' keeps "
            "adding monomials",
            source.location if source else Location(self.aug.problem.file),
            "the dynamics must not raise the degree: give the states weights so that no update "
            "raises the weighted degree (for example x+ = x + dt*v*cos(theta)); x+ = x*cos(theta) "
            "or x+ = x + dt*x**2 never close",
        )


def grevlex(m: Monomial) -> tuple:
    return (sum(m), tuple(-e for e in m))


def _expect_parameters(problem: Problem, aug: Augmenter, poly: Poly) -> Poly:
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
def _overflow_is_input_error(problem: Problem):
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


def _compile(problem: Problem, max_basis: int, pythagorean: bool,
             extra_monomials: list[dict[str, int]] | None) -> CompiledSystem:
    started = time.perf_counter()
    aug = Augmenter(problem)
    rewritten = augment_dynamics(aug)
    constraint_exprs = []
    for c in problem.constraints:
        expr = aug.rewrite(aug.sympify(c.p), "constraint", c.p)
        if c.kind == "goal":
            expr = -expr
        constraint_exprs.append((c, expr))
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
    n_known = len(aug.known_names)

    def state_known_split(poly: Poly):
        exps = poly.exponents()
        return exps[:, :n_aug], exps[:, n_aug:n_aug + n_known], poly.coefs

    seeds: list[Monomial] = [(0,) * n_aug]
    for state in problem.states:
        i = aug.aug_names.index(state)
        for p in (1, 2):
            mono = [0] * n_aug
            mono[i] = p
            seeds.append(tuple(mono))
    for extra in extra_monomials or []:
        mono = [0] * n_aug
        for name, power in extra.items():
            mono[aug.aug_names.index(name)] = int(power)
        seeds.append(tuple(mono))
    shifted_cols = [aug.aug_names.index(x) for x in aug.shifted]

    def seeds_of(poly: Poly) -> list[Monomial]:
        # centred at a reference, a monomial brings every lower power of the shifted states
        return _downward_closure([tuple(int(e) for e in row) for row in poly.exponents()[:, :n_aug]],
                                 shifted_cols)

    for c, expr in constraint_exprs:
        q = aug.to_poly(expr, c.p)
        seeds += seeds_of(_expect_parameters(problem, aug, q * q))
        seeds += seeds_of(_expect_parameters(problem, aug, q))
    cost_polys = {}
    if stage is not None:
        cost_polys["stage"] = aug.to_poly(centre(aug, stage), problem.cost_stage)
        seeds += seeds_of(cost_polys["stage"])
    if terminal is not None:
        seeds += seeds_of(aug.to_poly(terminal, problem.cost_terminal))
    t_parsed = time.perf_counter()

    closure = _Closure(aug, updates, max_basis)
    basis, features, transition = closure.run(seeds)

    # sort the basis in graded reverse lexicographic order for readable output
    order = sorted(range(len(basis)), key=lambda i: grevlex(basis[i]))
    remap = np.empty(len(basis), dtype=np.int64)
    remap[order] = np.arange(len(basis))
    basis = [basis[i] for i in order]
    transition["rows"] = remap[transition["rows"]]
    transition["cols"] = remap[transition["cols"]]
    index = {m: i for i, m in enumerate(basis)}

    constraints: list[ConstraintRows] = []
    for c in problem.constraints:
        steps = list(range(1, problem.steps + 1)) if c.kind == "obstacle" else [problem.steps]
        empty = np.zeros((len(steps), len(basis)))
        constraints.append(ConstraintRows(
            name=c.name, kind=c.kind, bound=c.bound, risk=c.risk, steps=steps, mean=empty,
            second=empty, text=c.p.text, tree=c.p.tree, sign=-1.0 if c.kind == "goal" else 1.0,
        ))

    feature_index = dict(features)
    stage_cost = {"cols": np.zeros(0, dtype=np.int64), "feats": np.zeros(0, dtype=np.int64),
                  "coefs": np.zeros(0)}
    if "stage" in cost_polys:
        smon, kmon, coefs = state_known_split(cost_polys["stage"])
        cols_, feats_ = [], []
        for row, krow in zip(smon, kmon):
            cols_.append(index[tuple(int(e) for e in row)])
            feats_.append(feature_index.setdefault(tuple(int(e) for e in krow), len(feature_index)))
        stage_cost = {"cols": np.array(cols_, dtype=np.int64), "feats": np.array(feats_, dtype=np.int64),
                      "coefs": np.array(coefs, dtype=float)}
    feature_list = [None] * len(feature_index)
    for mono, i in feature_index.items():
        feature_list[i] = mono

    report = {}
    for state in problem.states:
        i = aug.aug_names.index(state)
        one = [0] * n_aug
        one[i] = 1
        two = [0] * n_aug
        two[i] = 2
        report[state] = (index[tuple(one)], index[tuple(two)])

    nominal = {
        "dynamics": {s: problem.dynamics[s].tree for s in problem.states},
        "initial": {s: problem.initial[s].mean for s in problem.states},
        "noise": {w: d.mean for w, d in problem.noise.items()},
        "parameters": {p: d.mean for p, d in problem.parameters.items()},
        "goal": problem.goal.p.tree if problem.goal is not None else None,
    }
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
        constraints=constraints,
        stage_cost=stage_cost,
        terminal_cost=np.zeros(len(basis)),
        report=report,
        nominal=nominal,
        timings={"augment": t_parsed - started, "closure": done - t_parsed},
        shifted=list(aug.shifted),
        known_inputs=["t"] + reference_inputs(aug.shifted),
        parameters=dict(problem.parameters),
        initial=dict(problem.initial),
        terminal_tree=problem.cost_terminal.tree if problem.cost_terminal else None,
        shift_pattern=shift_pattern(basis, [aug.aug_names.index(x) for x in aug.shifted]),
        moment_accuracy=max([1e-14] + [LOGNORMAL_TOLERANCE for d in problem.noise.values()
                                       if isinstance(d, LogNormal)]),
    )
    return recentred(template, template.guess_controls())


def _downward_closure(monomials: list[Monomial], columns: list[int]) -> list[Monomial]:
    """Every monomial with the same exponents outside ``columns`` and lower or equal ones in them."""
    import itertools

    out: set[Monomial] = set()
    for m in set(monomials):
        ranges = [range(m[c] + 1) for c in columns]
        for powers in itertools.product(*ranges):
            mono = list(m)
            for c, e in zip(columns, powers):
                mono[c] = e
            out.add(tuple(mono))
    return sorted(out, key=grevlex)


def parameter_moments(problem: Problem, name: str, t: float = 0.0) -> ParameterMoments:
    """Moments over the parameters of an obstacle (or the goal) for deterministic states."""
    with _overflow_is_input_error(problem):
        return _parameter_moments(problem, name, t)


def _parameter_moments(problem: Problem, name: str, t: float) -> ParameterMoments:
    constraint = next((c for c in problem.constraints if c.name == name), None)
    if constraint is None:
        raise InputError(f"no obstacle named '{name}'", Location(problem.file),
                         "obstacles: " + ", ".join(o.name for o in problem.obstacles))
    aug = Augmenter(problem)
    expr = aug.rewrite(aug.sympify(constraint.p), "constraint", constraint.p)
    aug.build_space()
    q = aug.to_poly(expr, constraint.p)
    n_aug = len(aug.aug_names)
    known = {i: v for i, v in _known_at(aug, t).items()}

    def split(poly: Poly):
        poly = poly.substitute_constants(known)
        exps = poly.exponents()
        return exps[:, :n_aug], poly.coefs

    mean = split(_expect_parameters(problem, aug, q))
    second = split(_expect_parameters(problem, aug, q * q))
    used = [p for p in problem.parameters if p in constraint.p.symbols]
    by_parameter = None
    if len(used) == 1:
        col = aug.space.index(used[0])
        q_t = q.substitute_constants(known)
        exps = q_t.exponents()
        by_parameter = {}
        for power in np.unique(exps[:, col]):
            rows = exps[:, col] == power
            by_parameter[int(power)] = (exps[rows][:, :n_aug], q_t.coefs[rows])
    return ParameterMoments(list(aug.aug_names), mean, second, by_parameter, used[0] if len(used) == 1 else None)


def _known_at(aug: Augmenter, t: float) -> dict[int, float]:
    from riskplan.spec.expressions import evaluate, symbols

    values = {}
    for name, tree in zip(aug.known_names, aug.known_trees):
        if symbols(tree) <= {"t"}:  # controls and the reference cannot appear in an obstacle
            values[aug.space.index(name)] = float(evaluate(tree, {"t": t}, np.sin, np.cos))
    return values
