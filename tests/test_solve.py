"""Solving and verifying the shipped problems; both transcriptions agree."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import PROBLEMS

from riskplan.bounds import BOUNDS
from riskplan.compile import compile_problem
from riskplan.nlp.shooting import TRANSCRIPTIONS
from riskplan.solve import solve
from riskplan.spec import load_problem

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def underwater_system():
    return compile_problem(load_problem(PROBLEMS / "underwater_feasible.yaml"))


def test_transcriptions_agree(underwater_system):
    single = solve(underwater_system, "single")
    multiple = solve(underwater_system, "multiple")
    assert single.status == multiple.status == "solved"
    assert single.objective == pytest.approx(multiple.objective, rel=1e-5)
    assert np.allclose(single.controls, multiple.controls, atol=1e-3)
    # with v >= 0 the optimum is a straight line at constant speed, cost about 19.15
    assert single.objective == pytest.approx(19.15, abs=0.01)
    assert single.variables == 20 and single.constraints == 41
    assert multiple.variables == 20 + 65 * 10


def test_solve_and_verify_underwater_feasible(cli, tmp_path):
    solution = tmp_path / "uw.json"
    traj = tmp_path / "uw.csv"
    result = cli("solve", PROBLEMS / "underwater_feasible.yaml", "-o", solution, "--csv", traj)
    assert result.code == 0, result.stderr
    doc = json.loads(solution.read_text())
    assert doc["status"] == "solved" and doc["solver_status"] == "Solve_Succeeded"
    for key in ("controls", "objective", "bound", "risk_bounds", "nlp", "iterations", "timings_s",
                "problem_sha256", "riskplan_version"):
        assert key in doc
    assert set(doc["timings_s"]) >= {"parse", "compile", "nlp_build", "solve", "total"}
    assert all(len(v) == 10 for v in doc["controls"].values())
    assert all(max(v) <= 0.1 + 1e-6 for v in doc["risk_bounds"]["obstacles"].values())
    assert doc["risk_bounds"]["goal"] <= 0.1 + 1e-6
    assert "unimodality" in doc["certification"]["goal"]
    rows = traj.read_text().splitlines()
    assert len(rows) == 12 and rows[0].startswith("k,t,v,theta,x_mean,x_std,y_mean,y_std,risk_blob")
    assert rows[-1].split(",")[2] == ""  # no control at k = T
    assert rows[1].split(",")[-1] == ""  # no risk at k = 0

    report_path = tmp_path / "report.json"
    result = cli("verify", PROBLEMS / "underwater_feasible.yaml", solution, "--samples", "40000",
                 "-o", report_path)
    assert result.code == 0, result.stderr
    report = json.loads(report_path.read_text())
    assert report["passed"] and report["samples"] == 40000
    assert report["goal"]["reach"] >= 0.9
    for ob in report["obstacles"].values():
        assert ob["max_measured"] <= 0.1
        assert len(ob["steps"]) == 11 and ob["steps"][0]["bound"] is None
    # the moment bound is a bound: never below the measured frequency (beyond noise)
    for ob in report["obstacles"].values():
        for row in ob["steps"][1:]:
            assert row["moment_bound"] >= row["ci"][0]


def test_faithful_underwater_is_reported_infeasible(cli, tmp_path):
    out = tmp_path / "uw.json"
    result = cli("solve", PROBLEMS / "underwater.yaml", "-o", out)
    assert result.code == 3, result.stderr
    message = " ".join(result.stderr.split())
    assert "goal constraint cannot be met" in message
    assert "needed: <= 0.1" in message
    doc = json.loads(out.read_text())
    assert doc["status"] == "infeasible"
    best = doc["phase1"]["goal_best_bound"]
    assert 0.7 < best < 0.8  # about 0.75 with VP: the bound cannot certify the goal


def test_stdout_json_is_clean(cli, tmp_path):
    result = cli("solve", PROBLEMS / "underwater_feasible.yaml", "-o", "-", "--verbose")
    assert result.code == 0
    doc = json.loads(result.stdout)
    assert doc["status"] == "solved"


def test_failed_run_never_replaces_a_solved_file(cli, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    target = tmp_path / "plan.solution.json"
    assert cli("solve", PROBLEMS / "underwater_feasible.yaml", "-o", target).code == 0
    before = target.read_text()
    result = cli("solve", PROBLEMS / "underwater.yaml", "-o", target)
    assert result.code == 3
    assert target.read_text() == before
    failed = tmp_path / "plan.failed.json"
    assert json.loads(failed.read_text())["status"] == "infeasible"
    assert "plan.failed.json" in " ".join(result.stderr.split())


def test_verify_exits_1_when_a_bound_is_exceeded(cli, tmp_path):
    # drive straight through the disk at (0.4, -0.5): heading -51 degrees
    plan = {"controls": {"v": [0.64] * 10, "theta": [-0.896] * 10}}
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(plan))
    result = cli("verify", PROBLEMS / "underwater_feasible.yaml", path, "--samples", "20000")
    assert result.code == 1
    assert "verification failed" in result.stderr


def test_verify_exits_1_for_a_plan_not_solved(cli, tmp_path):
    out = tmp_path / "uw.json"
    assert cli("solve", PROBLEMS / "underwater.yaml", "-o", out).code == 3
    result = cli("verify", PROBLEMS / "underwater.yaml", out, "--samples", "5000")
    assert result.code == 1 and "plan not solved" in result.stderr


def test_verify_depends_only_on_seed_and_samples(tmp_path):
    from riskplan.verify.montecarlo import simulate

    problem = load_problem(PROBLEMS / "underwater_feasible.yaml")
    controls = np.column_stack([np.full(10, 0.98), np.full(10, 0.98)])
    a, _ = simulate(problem, controls, 70_000, seed=5)
    b, _ = simulate(problem, controls, 70_000, seed=5)
    c, _ = simulate(problem, controls, 70_000, seed=6)
    assert all(np.array_equal(a.obstacle_hits[k], b.obstacle_hits[k]) for k in a.obstacle_hits)
    assert a.goal_reached == b.goal_reached != c.goal_reached
    # nor on how many workers share the chunks, nor on whether they are forked processes
    # (a process without other threads) or threads (here: while another thread runs)
    import sys
    import threading

    from riskplan.verify.montecarlo import _chunk_runner

    forks = sys.platform.startswith("linux")
    pool, _task = _chunk_runner(problem, controls, 2, 2)
    with pool:
        assert type(pool).__name__ == ("ProcessPoolExecutor" if forks else "ThreadPoolExecutor")
    one, _ = simulate(problem, controls, 70_000, seed=5, workers=1)
    two, kept_two = simulate(problem, controls, 70_000, seed=5, workers=2, keep=300)
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        pool, _task = _chunk_runner(problem, controls, 2, 2)
        with pool:
            assert type(pool).__name__ == "ThreadPoolExecutor"
        threads, kept_threads = simulate(problem, controls, 70_000, seed=5, workers=2, keep=300)
    finally:
        stop.set()
        other.join()
    for run in (two, threads):
        assert one.goal_reached == run.goal_reached == a.goal_reached
        assert all(np.array_equal(one.obstacle_hits[k], run.obstacle_hits[k]) for k in a.obstacle_hits)
        assert np.allclose(one.state_mean, run.state_mean, rtol=0, atol=1e-12)
    assert np.array_equal(kept_two, kept_threads) and kept_two.shape == (11, 300, 2)


def test_lbfgs_continues_with_exact_hessians_within_the_iteration_limit():
    """Aerial's L-BFGS run creeps with four ball constraints active: after LBFGS_ITERATIONS
    IPOPT continues with exact Hessians from the last iterate; the iteration limit counts
    both runs, and L-BFGS alone from the same start reaches the same plan (where it may stop
    unable to make a step at it: rounding-level changes to the program flip its creeping run
    between Solve_Succeeded and Error_In_Step_Computation at the same point). (Properties,
    not iteration counts, which move with any IPOPT or CasADi release.)"""
    from riskplan.nlp.transcription import build
    from riskplan.solve.ipopt import (
        LBFGS_ITERATIONS,
        make_solver,
        run_solver,
        solve_program,
    )
    from riskplan.solve.search import goal_phase1, initial_guess

    system = compile_problem(load_problem(PROBLEMS / "aerial.yaml"))
    _, start, _ = goal_phase1(system, "single", initial_guess(system), False, enough=0.9)
    program = build(system, "single", start)
    attempt, _ = solve_program(program)
    assert attempt.solver_status == "Solve_Succeeded"
    capped, _ = solve_program(program, max_iter=LBFGS_ITERATIONS + 2)
    assert capped.iterations <= LBFGS_ITERATIONS + 2
    solver, _ = make_solver(program, max_iter=3000, hessian="limited-memory")
    reference = run_solver(solver, program, program.x0)
    assert reference.solver_status in ("Solve_Succeeded", "Error_In_Step_Computation",
                                       "Search_Direction_Becomes_Too_Small")
    assert attempt.objective == pytest.approx(reference.objective, rel=1e-6)
    assert np.allclose(attempt.controls, reference.controls, atol=1e-4)


@pytest.mark.parametrize("violation, stationarity, cold", [
    (1e-3, 5.0, False),     # near a solution: warm, with the multipliers
    (2.4e3, 3.3e3, True),   # L-BFGS stopped in restoration
    (0.28, 9.7e3, True),    # feasible enough, far from stationary
])
def test_the_exact_continuation_starts_cold_far_from_a_solution(monkeypatch, violation, stationarity, cold):
    """After L-BFGS's share, IPOPT continues with exact Hessians: from the last iterate and
    its multipliers (a warm start at a small mu) where that iterate is near a solution, from
    the iterate alone (a cold start) where its violation or dual infeasibility is large."""
    from types import SimpleNamespace

    from riskplan.solve import ipopt

    made, runs = [], []

    def fake_make_solver(program, verbose=False, max_iter=1000, hessian=None, warm=False, progress=None,
                         near=False):
        made.append({"hessian": hessian, "warm": warm, "max_iter": max_iter})
        return len(made) - 1, 0.0

    def fake_run_solver(solver, program, x0, lam_x0=None, lam_g0=None):
        runs.append({"solver": solver, "multipliers": lam_x0 is not None})
        status = "Maximum_Iterations_Exceeded" if len(runs) == 1 else "Solve_Succeeded"
        return ipopt.Attempt(np.zeros((1, 1)), 1.0, status, 30 if len(runs) == 1 else 7, 0.1, x=np.zeros(1),
                             lam_x=np.zeros(1), lam_g=np.zeros(1), violation=violation, stationarity=stationarity)

    monkeypatch.setattr(ipopt, "make_solver", fake_make_solver)
    monkeypatch.setattr(ipopt, "run_solver", fake_run_solver)
    method = SimpleNamespace(continues_with_exact_hessian=lambda steps: True)
    program = SimpleNamespace(method=method, steps=10)
    attempt = ipopt.Solvers(program, max_iter=100).solve(np.zeros(1))  # type: ignore[arg-type]
    continued = made[runs[1]["solver"]]
    assert continued["hessian"] == "exact" and continued["warm"] == (not cold)
    assert continued["max_iter"] == 100 - ipopt.LBFGS_ITERATIONS
    assert runs[1]["multipliers"] == (not cold)
    assert attempt.iterations == 37 and attempt.solver_status == "Solve_Succeeded"



@pytest.mark.parametrize("continues, exact_first", [(True, True), (False, False)])
def test_a_start_near_a_solution_takes_exact_hessians_from_its_first_iteration(monkeypatch, continues,
                                                                               exact_first):
    """A start near a solution (a lower order's or a coarse horizon's plan) runs IPOPT with
    exact Hessians and the near start's barrier from its first iteration, with every iteration,
    where the transcription continues with exact Hessians at all; elsewhere L-BFGS first."""
    from types import SimpleNamespace

    from riskplan.solve import ipopt

    made = []

    def fake_make_solver(program, verbose=False, max_iter=1000, hessian=None, warm=False, progress=None,
                         near=False):
        made.append({"hessian": hessian, "near": near, "max_iter": max_iter})
        return len(made) - 1, 0.0

    def fake_run_solver(solver, program, x0, lam_x0=None, lam_g0=None):
        return ipopt.Attempt(np.zeros((1, 1)), 1.0, "Solve_Succeeded", 9, 0.1, x=np.zeros(1))

    monkeypatch.setattr(ipopt, "make_solver", fake_make_solver)
    monkeypatch.setattr(ipopt, "run_solver", fake_run_solver)
    method = SimpleNamespace(continues_with_exact_hessian=lambda steps: continues)
    program = SimpleNamespace(method=method, steps=10)
    ipopt.Solvers(program, max_iter=300, near=True).solve(np.zeros(1))  # type: ignore[arg-type]
    assert len(made) == 1 and made[0]["max_iter"] == 300
    assert (made[0]["hessian"] == "exact") == exact_first
    assert made[0]["hessian"] is None or made[0]["near"]   # L-BFGS (the method's own) or the near barrier


def test_multiple_shooting_on_a_long_horizon():
    """Underwater at T = 40 (dt = 0.025): IPOPT converges on multiple shooting by its own
    test (no iteration limit, no polish) to a plan as good as single shooting's (the two
    land in neighbouring local optima, 76.203 and 76.197); `riskplan bench` times it."""
    from riskplan.spec import problem_from_text

    text = (PROBLEMS / "underwater_feasible.yaml").read_text()
    assert "horizon: {steps: 10, dt: 0.1}" in text
    system = compile_problem(problem_from_text(text.replace("horizon: {steps: 10, dt: 0.1}",
                                                            "horizon: {steps: 40, dt: 0.025}")))
    multiple = solve(system, "multiple")
    single = solve(system, "single")
    assert multiple.status == single.status == "solved"
    assert multiple.solver_status == "Solve_Succeeded"
    assert multiple.objective == pytest.approx(single.objective, rel=1e-3)


@pytest.mark.parametrize("transcription", list(TRANSCRIPTIONS))
@pytest.mark.parametrize("path", [PROBLEMS / "aerial.yaml", PROBLEMS / "ground_vehicle.yaml",
                                  PROBLEMS.parent / "tests" / "assets" / "unicycle.yaml"])
def test_constraint_jacobian_matches_automatic_differentiation(path, transcription):
    """The Jacobian handed to IPOPT (forward sensitivities in single shooting, per-step
    blocks in multiple shooting) equals CasADi's own, away from the guess it was scaled
    on, with the same sparsity."""
    import casadi as ca

    from riskplan.nlp.transcription import build
    from riskplan.solve.search import initial_guess

    system = compile_problem(load_problem(path))
    program = build(system, transcription, initial_guess(system))
    x = program.x0 + 0.1 * np.random.default_rng(1).standard_normal(program.x0.shape)
    g, J = program.jac_g(x, ca.DM(0, 1))
    reference = ca.Function("reference", [program.x], [program.g, ca.jacobian(program.g, program.x)])(x)
    assert np.allclose(np.array(g), np.array(reference[0]), rtol=0, atol=1e-12)
    assert J.sparsity() == reference[1].sparsity()
    assert np.allclose(np.array(ca.densify(J)), np.array(ca.densify(reference[1])), rtol=1e-9,
                       atol=1e-12 * max(1.0, float(ca.mmax(ca.fabs(reference[1])))))


@pytest.mark.parametrize("transcription", list(TRANSCRIPTIONS))
@pytest.mark.parametrize("variant", ["one-square", "full", "mission"])
def test_the_jacobian_with_appended_variables_matches_automatic_differentiation(variant, transcription):
    """With certificate variables (one-square or full, whose coefficient matching adds
    equality rows) or the mission risk's allocation, the transcription's columns are still
    written by hand and only the appended ones come from CasADi: the same Jacobian."""
    import dataclasses

    import casadi as ca

    from riskplan.nlp.transcription import build
    from riskplan.solve.search import initial_guess

    problem = load_problem(PROBLEMS.parent / "tests" / "assets" / "moments" / "point_bimodal.yaml")
    if variant == "mission":
        problem = dataclasses.replace(problem, mission_risk=0.05)
    system = compile_problem(problem)
    full = frozenset({len(system.constraints) - 1}) if variant == "full" else frozenset()
    program = build(system, transcription, initial_guess(system), full=full, variables="moments")  # not the means
    assert (program.n_dynamics > 0) == (variant == "full" or transcription == "multiple")
    x = program.x0 + 0.05 * np.random.default_rng(2).standard_normal(program.x0.shape)
    g, J = program.jac_g(x, ca.DM(0, 1))
    reference = ca.Function("reference", [program.x], [program.g, ca.jacobian(program.g, program.x)])(x)
    assert np.allclose(np.array(g), np.array(reference[0]), rtol=0, atol=1e-12)
    assert np.allclose(np.array(ca.densify(J)), np.array(ca.densify(reference[1])), rtol=1e-9,
                       atol=1e-12 * max(1.0, float(ca.mmax(ca.fabs(reference[1])))))


@pytest.mark.slow
@pytest.mark.parametrize("transcription", list(TRANSCRIPTIONS))
@pytest.mark.parametrize("name", ["underwater_feasible.yaml", "aerial.yaml", "ground_vehicle.yaml"])
def test_every_registered_transcription_solves_every_shipped_problem(name, transcription):
    """Each transcription of the registry plans each shipped problem and Monte Carlo
    confirms the plan (from one start the two may end in different local optima: aerial
    costs 134.9 in single shooting, 156.8 in multiple)."""
    from riskplan.verify.binomial import clopper_pearson
    from riskplan.verify.montecarlo import simulate

    problem = load_problem(PROBLEMS / name)
    system = compile_problem(problem)
    result = solve(system, transcription)
    assert result.status == "solved" and result.transcription == transcription, result.message
    counts, _ = simulate(problem, result.controls, 100_000, seed=7)
    for o in problem.obstacles:
        assert clopper_pearson(int(counts.obstacle_hits[o.name][1:].max()), 100_000)[0] <= o.risk
    assert clopper_pearson(100_000 - counts.goal_reached, 100_000)[0] <= problem.goal.risk


@pytest.mark.slow
@pytest.mark.parametrize("bound", list(BOUNDS))
@pytest.mark.parametrize("name", ["underwater_feasible.yaml", "aerial.yaml", "ground_vehicle.yaml"])
def test_every_registered_bound_solves_every_shipped_problem(name, bound):
    """Each bound of the registry plans each shipped problem, and Monte Carlo confirms it."""
    from riskplan.spec import problem_from_text
    from riskplan.verify.binomial import clopper_pearson
    from riskplan.verify.montecarlo import simulate

    text = (PROBLEMS / name).read_text().replace("\nbound: vp", f"\nbound: {bound}")
    problem = problem_from_text(text, name)
    assert all(c.bound == bound for c in problem.constraints)
    result = solve(compile_problem(problem))
    assert result.status == "solved", result.message
    counts, _ = simulate(problem, result.controls, 100_000, seed=7)
    for o in problem.obstacles:
        assert clopper_pearson(int(counts.obstacle_hits[o.name][1:].max()), 100_000)[0] <= o.risk
    assert clopper_pearson(100_000 - counts.goal_reached, 100_000)[0] <= problem.goal.risk
