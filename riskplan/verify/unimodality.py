"""Is q unimodal where VP needs it? Hartigan's dip test on Monte Carlo samples of q.

The Vysochanskij-Petunin bound holds only for unimodal q. Unimodal inputs do not make q
unimodal (q is a polynomial of them: an obstacle whose unsafe set has two regions gives a
bimodal q), so the test looks at q itself: at each VP-bounded constraint's binding step,
``SAMPLES`` seeded draws of q from the true system, and the dip test (the ``diptest``
package) at level ``LEVEL``. A rejection is a warning, not a verdict: it names the
constraint and step and suggests the distribution-free bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from riskplan.spec.expressions import evaluate_all
from riskplan.spec.problem import Problem

SAMPLES = 20_000
LEVEL = 0.01


@dataclass
class DipResult:
    constraint: str
    step: int
    dip: float
    p_value: float
    samples: int

    @property
    def rejected(self) -> bool:
        return self.p_value < LEVEL

    def warning(self) -> str:
        return (f"{self.constraint} at step {self.step}: q is not unimodal (Hartigan's dip test: "
                f"p = {self.p_value:.2g} < {LEVEL:g} on {self.samples:,} samples), but the VP bound "
                "assumes it; use 'bound: cantelli' (distribution-free) for this constraint")

    def to_json(self) -> dict[str, object]:
        return {"constraint": self.constraint, "step": self.step, "dip": self.dip, "p_value": self.p_value,
                "samples": self.samples, "level": LEVEL, "unimodal_rejected": self.rejected}


def sample_constraints(problem: Problem, controls: np.ndarray, wanted: dict[str, int], samples: int,
                       seed: int) -> dict[str, np.ndarray]:
    """Samples of q (p for obstacles, -p for the goal) at the step ``wanted[name]`` of each
    named constraint, from the original dynamics."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x0D1B]))
    state = {s: problem.initial[s].sample(rng, samples) for s in problem.states}
    params = {p: d.sample(rng, samples) for p, d in problem.parameters.items()}
    constraints = {c.name: c for c in problem.constraints if c.name in wanted}
    trees = [problem.dynamics[s].tree for s in problem.states]
    out: dict[str, np.ndarray] = {}
    for k in range(problem.steps + 1):
        env = {"t": k * problem.dt, "k": float(k), "dt": problem.dt, **state, **params}
        for name, c in constraints.items():
            if wanted[name] == k:
                value = np.broadcast_to(np.asarray(evaluate_all([c.p.tree], env, np.sin, np.cos)[0], dtype=float),
                                        (samples,))
                out[name] = -value if c.kind == "goal" else value.copy()
        if k == problem.steps or len(out) == len(constraints):
            break
        env.update({w: d.sample(rng, samples) for w, d in problem.noise.items()})
        env.update({c.name: float(v) for c, v in zip(problem.controls, controls[k])})
        state = dict(zip(problem.states, evaluate_all(trees, env, np.sin, np.cos)))
    return out


def binding_steps(bound_check: dict) -> dict[str, int]:
    """Each constraint's binding step in a solution's ``bound_check``: where its bound is
    largest against its risk."""
    return {name: int(entry["step"]) for name, entry in bound_check.items() if "step" in entry}


def dip_tests(problem: Problem, controls: np.ndarray, steps: dict[str, int], samples: int = SAMPLES,
              seed: int = 0) -> list[DipResult]:
    """The dip test of q at ``steps[name]`` for every VP-bounded constraint named there."""
    import diptest

    wanted = {c.name: steps[c.name] for c in problem.constraints if c.bound == "vp" and c.name in steps}
    if not wanted:
        return []
    values = sample_constraints(problem, np.asarray(controls, dtype=float), wanted, samples, seed)
    out = []
    for name, q in values.items():
        if np.ptp(q) == 0:
            continue  # a deterministic q is unimodal
        dip, p_value = diptest.diptest(q)
        out.append(DipResult(name, wanted[name], float(dip), float(p_value), samples))
    return out
