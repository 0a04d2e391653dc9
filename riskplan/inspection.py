"""What ``check`` and ``plot`` show of a problem: the compiled system's and the NLP's sizes,
and a plan drawn with its expected path, obstacles and a Monte Carlo cloud."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from riskplan.pipeline import compile_file


def check_file(path: str | Path, basis: bool = False) -> dict[str, Any]:
    """The compiled system's sizes, the NLP's, and warnings; with ``basis`` the moments carried."""
    from riskplan.nlp.transcription import auto_transcription, build
    from riskplan.solve import initial_guess
    from riskplan.spec.advice import problem_warnings

    problem, system, timings = compile_file(path, use_cache=False)
    guess = initial_guess(system)
    info: dict[str, Any] = {
        "problem": problem.name,
        "states": ", ".join(problem.states),
        "augmented_state": ", ".join(system.aug_vars),
        "angle_states": ", ".join(system.angle_states) or "none",
        "moments_carried": system.size,
        "max_moment_order": int(max(sum(m) for m in system.basis)),
        "control_features": len(system.features),
        "transition_entries": system.transition_terms,
        "shared_polynomials": system.shared().count,
        "chance_constraint_rows": int(sum(len(c.steps) for c in system.constraints)),
    }
    for transcription in ("single", "multiple"):
        program = build(system, transcription, guess)
        v, g = program.size
        info[f"nlp_{transcription}"] = f"{v} variables, {g} constraints"
    info["transcription_auto"] = auto_transcription(system)
    orders = [f"{c.name} {c.order}" for c in system.constraints if c.bound == "moments"]
    if orders:
        info["moments_bound_order"] = ", ".join(orders)
    info["warnings"] = problem_warnings(problem)
    info["notes"] = list(system.notes)
    if basis:
        info["basis"] = [system.monomial_name(i) for i in range(system.size)]
    info["parse_s"] = round(timings["parse"], 3)
    info["compile_s"] = round(timings["compile"], 3)
    return info


def plot_file(problem_path: str | Path, solution_path: str | Path, output: str, samples: int = 2000,
              seed: int = 0) -> None:
    """Draw a plan: expected path from exact moments, obstacles at expected parameters, and
    a cloud of Monte Carlo samples."""
    from riskplan.report.plots import plot_plan
    from riskplan.report.reading import controls_array, read_solution
    from riskplan.report.trajectory import state_statistics
    from riskplan.verify.montecarlo import simulate

    problem, system, _ = compile_file(problem_path)
    solution = read_solution(solution_path, problem)
    controls = controls_array(solution, problem)
    mean, _ = state_statistics(system, controls)
    counts, kept = simulate(problem, controls, samples, seed, keep=samples)
    assert kept is not None  # asked for with keep
    status = solution.get("status", "plan")
    # a baseline's risk_bounds are its own estimates, not certified bounds: not drawn as such
    method = solution.get("method", "moments")
    bounds = solution.get("risk_bounds") if method == "moments" else None
    label = status if method == "moments" else f"{status} by the {method} method, not certified"
    plot_plan(problem, mean, kept, output, title=f"{problem.name} ({label})", risk_bounds=bounds, counts=counts)
