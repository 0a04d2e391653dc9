"""The augmented state: problem expressions rewritten as polynomials.

A state that appears inside ``sin``/``cos`` of the dynamics is an *angle state*; it is
replaced by the pair c = cos(theta), s = sin(theta) (and kept itself, for its own mean and
spread). Every trigonometric call is expanded by the angle-addition formulas into
polynomials in

- the augmented state (x, theta, cos(theta), sin(theta), ...),
- *known atoms*: controls, ``t``, and cos/sin of expressions of controls and ``t``,
- *noise atoms*: w, cos(f w), sin(f w) for each noise w and frequency f,
- parameters (obstacles and goal only).

Two passes: the first walks the sympy expressions, checks each trigonometric argument and
registers the atoms; the second, with the variable space fixed, builds :class:`Poly`\\s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from riskplan.compile.poly import Poly, Space, reduce_pythagorean
from riskplan.moments import trig_moment
from riskplan.spec import expressions as ex
from riskplan.spec.problem import Expression, Problem, Scene

Tree = ex.Tree


def from_sympy(expr: Any) -> Tree:
    """A sympy expression of controls and t as an expression tree (plain data)."""
    if expr.is_Number or expr is sp.pi or (expr.is_number and not expr.free_symbols):
        value = float(expr)
        return ("num", value, repr(value))
    if expr.is_Symbol:
        return ("sym", expr.name)
    if expr.is_Add:
        return ("add", tuple(from_sympy(a) for a in expr.args))
    if expr.is_Mul:
        return ("mul", tuple(from_sympy(a) for a in expr.args))
    if expr.is_Pow:
        base, exponent = expr.args
        if exponent.is_Integer:
            return ("pow", from_sympy(base), int(exponent))
    if isinstance(expr, (sp.sin, sp.cos)):
        return ("call", "sin" if isinstance(expr, sp.sin) else "cos", from_sympy(expr.args[0]))
    raise ValueError(f"cannot represent {expr}")


@dataclass
class TrigCall:
    """cos or sin of sum(n_i theta_i) + sum(a_j w_j) + g(u, t)."""

    func: str
    angles: list[tuple[str, int]]
    noises: list[tuple[str, float]]
    known: Any  # sympy expression of controls and t, or 0


@dataclass
class Atoms:
    """What the first pass found."""

    angle_states: list[str] = field(default_factory=list)
    known_trig: list[Any] = field(default_factory=list)       # g expressions (normalized sign)
    noise_freqs: dict[str, list[float]] = field(default_factory=dict)
    uses_t: bool = False


class Augmenter:
    def __init__(self, problem: Scene):
        self.problem = problem
        names = problem.states + problem.control_names + list(problem.noise) + list(problem.parameters)
        self.sym = {n: sp.Symbol(n, real=True) for n in names}
        self.t = sp.Symbol("t", real=True)
        self.sym["t"] = self.t
        self.states = set(problem.states)
        self.controls = set(problem.control_names)
        self.noise = set(problem.noise)
        self.params = set(problem.parameters)
        self.atoms = Atoms(noise_freqs={w: [] for w in problem.noise})
        self.calls: dict[sp.Symbol, TrigCall] = {}
        self._call_keys: dict[tuple, sp.Symbol] = {}
        #: states carried as deviations from a reference trajectory (all but angle states)
        self.shifted: list[str] = []

    # -- pass 1 ------------------------------------------------------------------------
    def sympify(self, e: Expression) -> Any:
        table = dict(self.sym)
        dt = self.problem.dt if isinstance(self.problem, Problem) else 1.0
        table["dt"] = sp.Rational(repr(dt))
        table["k"] = self.t / table["dt"]
        return ex.to_sympy(e.tree, table)

    def rewrite(self, expr: Any, role: str, source: Expression) -> Any:
        """Replace every sin/cos call by a placeholder symbol, checking its argument."""
        if expr.free_symbols & {self.t}:
            self.atoms.uses_t = True
        if isinstance(expr, (sp.sin, sp.cos)):
            return self._trig(expr, role, source)
        if not expr.args:
            return expr
        return expr.func(*[self.rewrite(a, role, source) for a in expr.args])

    def _check_trig_scope(self, text: str, func: str, names: set[str], random: bool, role: str,
                          source: Expression) -> None:
        if names & self.params:
            raise source.error(
                f"'{text}': a parameter inside {func}(...) is not supported",
                "obstacles and goals must be polynomial in the parameters",
            )
        if random and role != "dynamics":
            raise source.error(
                f"'{text}': {func} of a state is not supported here",
                "obstacles, goal and cost must be polynomial in the states; sin/cos of states "
                "belong in the dynamics",
            )

    def _trig(self, call: Any, role: str, source: Expression) -> Any:
        func = "sin" if isinstance(call, sp.sin) else "cos"
        arg = sp.expand(call.args[0])
        names = {s.name for s in arg.free_symbols}
        random = names & (self.states | self.noise | self.params)
        text = str(call)
        self._check_trig_scope(text, func, names, bool(random), role, source)
        angles: list[tuple[str, int]] = []
        noises: list[tuple[str, float]] = []
        rest = arg
        for name in sorted(random):
            s = self.sym[name]
            coef = sp.diff(arg, s)
            if coef.free_symbols:
                raise source.error(
                    f"'{text}': '{name}' enters the argument of {func} nonlinearly or multiplied "
                    "by another quantity, so its exact moments cannot be carried",
                    "arguments must be n*theta + a*w + g(controls, t) with integer n and a number a",
                )
            if name in self.states:
                n = float(coef)
                if n != round(n):
                    raise source.error(
                        f"'{text}': state '{name}' has the non-integer coefficient {n:g} inside {func}",
                        "only integer multiples of an angle state (cos(theta), sin(2*theta)) keep the "
                        "moment system polynomial",
                    )
                angles.append((name, int(round(n))))
                if name not in self.atoms.angle_states:
                    self.atoms.angle_states.append(name)
            else:
                a = float(coef)
                noises.append((name, a))
                if abs(a) not in self.atoms.noise_freqs[name]:
                    self.atoms.noise_freqs[name].append(abs(a))
            rest = rest - coef * s
        rest = sp.expand(rest)
        known = 0
        if rest != 0:
            if rest.free_symbols:
                known = -rest if rest.could_extract_minus_sign() else rest
                if known not in self.atoms.known_trig:
                    self.atoms.known_trig.append(known)
            else:
                known = rest
        key = (func, tuple(angles), tuple(noises), rest)
        if key not in self._call_keys:
            placeholder = sp.Symbol(f"_trig{len(self._call_keys)}")
            self._call_keys[key] = placeholder
            self.calls[placeholder] = TrigCall(func, angles, noises, rest)
        return self._call_keys[key]

    # -- the space ---------------------------------------------------------------------
    def build_space(self) -> None:
        aug: list[str] = []
        self.pairs_state: list[tuple[str, str]] = []
        for s in self.problem.states:
            aug.append(s)
            if s in self.atoms.angle_states:
                aug += [f"cos({s})", f"sin({s})"]
                self.pairs_state.append((f"cos({s})", f"sin({s})"))
        known: list[str] = list(self.problem.control_names)
        self.known_trees: list[Tree] = [("sym", u) for u in self.problem.control_names]
        if self.atoms.uses_t:
            known.append("t")
            self.known_trees.append(("sym", "t"))
        for name in reference_inputs(self.shifted):
            known.append(name)
            self.known_trees.append(("sym", name))
        self.pairs_known: list[tuple[str, str]] = []
        self.known_trig_names: dict[Any, tuple[str, str]] = {}
        for g in self.atoms.known_trig:
            c, s = f"cos({g})", f"sin({g})"
            known += [c, s]
            self.known_trees += [("call", "cos", from_sympy(g)), ("call", "sin", from_sympy(g))]
            self.pairs_known.append((c, s))
            self.known_trig_names[g] = (c, s)
        noise: list[str] = []
        # (free, reduced): reduced^2 is rewritten as 1 - free^2 (reduce_pythagorean)
        self.pairs_noise: list[tuple[str, str]] = []
        for w, dist in self.problem.noise.items():
            noise.append(w)
            for f in self.atoms.noise_freqs[w]:
                c, s = _noise_atom("cos", w, f), _noise_atom("sin", w, f)
                noise += [c, s]
                self.pairs_noise.append((c, s) if _sine_is_larger(dist, f) else (s, c))
        self.aug_names = aug
        self.known_names = known
        self.noise_names = noise
        self.space = Space(tuple(aug + known + noise + list(self.problem.parameters)))
        index = self.space.index
        self.pairs = [(index(free), index(reduced)) for free, reduced in
                      self.pairs_state + self.pairs_known + self.pairs_noise]
        self._trig_cache: dict[sp.Symbol, Poly] = {}

    # -- pass 2 ------------------------------------------------------------------------
    def to_poly(self, expr: Any, source: Expression) -> Poly:
        placeholders = [s for s in expr.free_symbols if s in self.calls]
        plain = [s for s in expr.free_symbols if s not in self.calls]
        gens = sorted(plain, key=lambda s: s.name) + sorted(placeholders, key=lambda s: s.name)
        if not gens:
            return Poly.constant(self.space, float(expr))
        try:
            poly = sp.Poly(sp.expand(expr), *gens)
        except sp.PolynomialError:
            raise source.error(f"'{source.text}' is not polynomial in its random quantities") from None
        gen_polys = [self._gen(g) for g in gens]
        total = Poly.constant(self.space, 0.0)
        chunks: list[Poly] = []
        for monom, coeff in poly.terms():
            try:
                value = float(coeff)
            except TypeError:
                raise source.error(f"'{source.text}': coefficient '{coeff}' is not a number") from None
            term = Poly.constant(self.space, value)
            for g, e in zip(gen_polys, monom):
                if e:
                    term = term * (g**e)
            chunks.append(term)
        for chunk in chunks:
            total = total + chunk
        return reduce_pythagorean(total, self.pairs)

    def _gen(self, g: sp.Symbol) -> Poly:
        if g in self.calls:
            if g not in self._trig_cache:
                self._trig_cache[g] = self._trig_poly(self.calls[g])
            return self._trig_cache[g]
        return Poly.variable(self.space, g.name)

    def _trig_poly(self, call: TrigCall) -> Poly:
        one = Poly.constant(self.space, 1.0)
        C, S = one, Poly.constant(self.space, 0.0)

        def combine(C, S, Ci, Si):
            return C * Ci - S * Si, S * Ci + C * Si

        for name, n in call.angles:
            c = Poly.variable(self.space, f"cos({name})")
            s = Poly.variable(self.space, f"sin({name})")
            Cn, Sn = one, Poly.constant(self.space, 0.0)
            for _ in range(abs(n)):
                Cn, Sn = combine(Cn, Sn, c, s)
            if n < 0:
                Sn = -Sn
            C, S = combine(C, S, Cn, Sn)
        for name, a in call.noises:
            c = Poly.variable(self.space, _noise_atom("cos", name, abs(a)))
            s = Poly.variable(self.space, _noise_atom("sin", name, abs(a)))
            C, S = combine(C, S, c, s if a > 0 else -s)
        g = call.known
        if g != 0:
            if g.free_symbols:
                sign = -1.0 if g.could_extract_minus_sign() else 1.0
                cname, sname = self.known_trig_names[-g if sign < 0 else g]
                c = Poly.variable(self.space, cname)
                s = Poly.variable(self.space, sname).scale(sign)
            else:
                c = Poly.constant(self.space, float(sp.cos(g)))
                s = Poly.constant(self.space, float(sp.sin(g)))
            C, S = combine(C, S, c, s)
        result = C if call.func == "cos" else S
        return reduce_pythagorean(result, self.pairs)


def reference_inputs(shifted: list[str]) -> list[str]:
    """Names of the per-step numbers of the reference trajectory r: ``ref:x`` is r_k for
    every shifted state x (it appears only where the dynamics are not translation invariant)."""
    return [f"ref:{s}" for s in shifted]


def centre(aug: Augmenter, expr: Any) -> Any:
    """``expr`` with every shifted state x replaced by x + ref:x (x is then the deviation)."""
    table = {aug.sym[s]: aug.sym[s] + aug.sym[f"ref:{s}"] for s in aug.shifted}
    return expr.xreplace(table) if table else expr


def _noise_atom(func: str, noise: str, freq: float) -> str:
    return f"{func}({noise})" if freq == 1.0 else f"{func}({freq:g}*{noise})"


def _sine_is_larger(dist: Any, freq: float) -> bool:
    """Whether E[sin(f w)^2] > E[cos(f w)^2], i.e. E[cos(2 f w)] < 0. The Pythagorean identity
    rewrites the square of the larger atom through the smaller one, whose powers are then
    kept: for noise of small f w, sin(f w)^8 stays a moment of size (f w)^8, where written
    through cosines it is a sum of O(1) terms that cancel to it (measured on aerial.yaml at
    order 8: transition coefficients known to 1e-6 of themselves and worse, E[(q - E q)^8]
    of a ball 4x its own value in error; kept in sines, to 1e-14)."""
    return trig_moment(dist, 0, [(2.0 * freq, 1, 0)]) < 0.0


def augment_dynamics(aug: Augmenter) -> dict[str, dict]:
    """First pass over the dynamics: every state's update with its sin/cos calls replaced,
    and the cos/sin updates of each angle state (checked to be theta + d(u, w, t))."""
    problem = aug.problem
    rewritten = {}
    for state in problem.states:
        source = problem.dynamics[state]
        rewritten[state] = (aug.rewrite(aug.sympify(source), "dynamics", source), source)
    # every state that is not an angle is carried as its deviation from a reference
    # trajectory r: x = r_k + d_k, so d_{k+1} = d_k + g(r_k + d_k, ...) + (r_k - r_{k+1}) for
    # x_{k+1} = x_k + g. The compiled update is d + g(r + d); the constant shift by
    # r_k - r_{k+1} is a numeric binomial map applied after it (see compile.centre), and a
    # translation-invariant g never sees r at all
    aug.shifted = [s for s in problem.states if s not in aug.atoms.angle_states]
    for name in reference_inputs(aug.shifted):
        aug.sym[name] = sp.Symbol(name, real=True)
    for state in aug.shifted:
        source = problem.dynamics[state]
        x = aug.sym[state]
        increment = centre(aug, aug.sympify(source) - x)
        rewritten[state] = (aug.rewrite(x + increment, "dynamics", source), source)
    # angle states: their own update must be theta + d(u, w, t)
    increments = {}
    for theta in aug.atoms.angle_states:
        source = problem.dynamics[theta]
        expr = aug.sympify(source)
        d = sp.expand(expr - aug.sym[theta])
        bad = {s.name for s in d.free_symbols} & aug.states
        if bad:
            raise source.error(
                f"'{theta}' appears inside sin/cos, so it is an angle state and its update must be "
                f"{theta} + d(controls, noise, t); here the increment depends on {', '.join(sorted(bad))}",
            )
        for w in sorted(aug.noise & {s.name for s in d.free_symbols}):
            coef = sp.diff(d, aug.sym[w])
            if coef.free_symbols:
                raise source.error(
                    f"'{theta}' appears inside sin/cos, so it is an angle state, and its increment "
                    f"'{sp.sstr(d)}' carries the noise '{w}' times '{sp.sstr(coef)}': inside sin/cos of "
                    f"{theta} that product has no exact moments",
                    f"write the increment as g(controls, t) + a*{w} with a number a (for example "
                    f"dt*(omega + {w})), or keep {theta} out of sin/cos",
                )
        increments[theta] = d
    cs_rewritten = {}
    for theta, d in increments.items():
        source = problem.dynamics[theta]
        arg = aug.sym[theta] + d
        cs_rewritten[theta] = (aug.rewrite(sp.cos(arg), "dynamics", source),
                               aug.rewrite(sp.sin(arg), "dynamics", source), source)
    return {"rewritten": rewritten, "cs": cs_rewritten}


def build_updates(aug: Augmenter, rewritten: dict) -> dict[str, Poly]:
    """Second pass: the update polynomial of every augmented state variable."""
    updates: dict[str, Poly] = {}
    for state, (expr, source) in rewritten["rewritten"].items():
        updates[state] = aug.to_poly(expr, source)
    for theta, (cexpr, sexpr, source) in rewritten["cs"].items():
        updates[f"cos({theta})"] = aug.to_poly(cexpr, source)
        updates[f"sin({theta})"] = aug.to_poly(sexpr, source)
    return updates
