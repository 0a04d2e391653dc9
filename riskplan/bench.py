"""``riskplan bench``: wall times of every stage, NLP sizes and peak memory, per problem.

Whole processes are timed the way users run them: *cold* is a new process with an empty
compile cache, *warm* a new process whose compiled problem is in the cache. Each run is a
child process (``os.wait4`` gives its own peak memory); the stage times come from the
solution and report JSON that the run writes. The horizon series times warm solve
processes of one problem with T = 10 ... 320 steps (dt = total time / T) with ``auto``,
single and multiple shooting and fits the exponent of time ~ T^p.
"""

from __future__ import annotations

import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from riskplan.status import Status

#: seconds the paper reports (MATLAB + CasADi + IPOPT, i7 2.6 GHz)
PAPER_SECONDS = {"underwater_feasible": 158.0, "underwater": 158.0, "aerial": 7.0, "ground_vehicle": 300.0}
HORIZONS = (10, 20, 40, 80, 160, 320)
SERIES_TRANSCRIPTIONS = ("auto", "single", "multiple")
#: a transcription whose solve process took longer than this is not run at longer horizons
SKIP_AFTER_S = 60.0


def _run(args: list[str], cache: str) -> tuple[float, int, int]:
    """Run ``python -m riskplan ARGS`` in a child; returns (wall seconds, exit code, peak KiB)."""
    env = dict(os.environ, RISKPLAN_CACHE_DIR=cache)
    started = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "riskplan", *args], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    return time.perf_counter() - started, proc.returncode, int(usage.ru_maxrss)


def _stats(values: list[float]) -> dict[str, float]:
    return {"median": statistics.median(values), "min": min(values), "max": max(values)}


def times(ratio: float) -> str:
    """A speed-up as the table shows it: whole above 10, else two digits (a cold solve slower
    than the paper's, aerial at order 8 with its 120 s compile, read "0x")."""
    return f"{ratio:.0f}x" if ratio >= 10 else f"{ratio:.2g}x"


def nlp_sizes(problem_path: str, bound: str | None = None, order: int | str | None = None) -> dict[str, Any]:
    """Variables, constraints and non-zeros of the constraint Jacobian and of the exact
    Hessian of the Lagrangian, for both transcriptions (with ``bound`` and ``order`` in place
    of the file's, as ``solve --bound --order``)."""
    import casadi as ca

    from riskplan.compile.cache import compiled
    from riskplan.nlp.transcription import build
    from riskplan.options import SolveOptions
    from riskplan.pipeline import with_options
    from riskplan.solve import initial_guess
    from riskplan.spec import load_problem

    problem = with_options(load_problem(problem_path), SolveOptions(bound=bound, order=order))
    system, _ = compiled(problem, use_cache=False)
    guess = initial_guess(system)
    out: dict[str, Any] = {"moments": system.size}
    for transcription in ("single", "multiple"):
        program = build(system, transcription, guess)
        solver = ca.nlpsol("sizes", "ipopt", {"x": program.x, "f": program.f, "g": program.g},
                           {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"})
        out[transcription] = {
            "variables": program.size[0],
            "constraints": program.size[1],
            "jacobian_nnz": int(solver.get_function("nlp_jac_g").sparsity_out(1).nnz()),
            "hessian_nnz": int(solver.get_function("nlp_hess_l").sparsity_out(0).nnz()),
        }
    return out


def bench_problem(path: Path, repeat: int, samples: int, work: Path, bound: str | None = None,
                  order: int | str | None = None) -> dict[str, Any]:
    """One problem's cold and warm solve processes, its verify processes and NLP sizes; with
    ``bound`` and ``order``, every solve is ``solve --bound --order``."""
    name = path.stem
    flags = (["--bound", bound] if bound is not None else []) + (["--order", str(order)] if order is not None else [])
    result: dict[str, Any] = {"problem": name, "file": str(path)}
    peaks: list[int] = []
    stages: dict[str, list[float]] = {}
    solution = work / f"{name}.solution.json"
    cache = str(work / f"cache-{name}")

    def solves(kind: str, cache_of_run) -> tuple[list[float], dict, int]:
        walls, doc, code = [], {}, 0
        for _ in range(repeat):
            wall, code, peak = _run(["solve", str(path), "-o", str(solution), "-q", *flags], cache_of_run())
            walls.append(wall)
            peaks.append(peak)
            doc = json.loads(solution.read_text())
            for key, value in doc["timings_s"].items():
                stages.setdefault(f"{kind}_{key}", []).append(value)
        return walls, doc, code

    cold, _, _ = solves("cold", lambda: tempfile.mkdtemp(dir=work, prefix="cold-"))
    _run(["solve", str(path), "-o", str(solution), "-q", *flags], cache)  # fill the cache
    warm, doc, code = solves("warm", lambda: cache)
    result["status"] = doc["status"]
    result["exit_code"] = code
    result["objective"] = doc.get("objective")
    result["iterations"] = doc["iterations"]
    result["transcription"] = doc["nlp"]["transcription"]
    result["solve_process_s"] = {"cold": _stats(cold), "warm": _stats(warm)}
    result["stages_s"] = {key: _stats(values) for key, values in stages.items()}
    result["peak_memory_mib"] = max(peaks) / 1024
    if doc["status"] == Status.SOLVED:
        report = work / f"{name}.report.json"
        sims, walls = [], []
        for _ in range(repeat):
            wall, vcode, peak = _run(["verify", str(path), str(solution), "-n", str(samples), "-o", str(report),
                                      "-q"], cache)
            walls.append(wall)
            peaks.append(peak)
            data = json.loads(report.read_text())
            sims.append(data["timings_s"]["simulate"])
        result["verify"] = {
            "samples": samples, "simulate_s": _stats(sims), "process_s": _stats(walls), "passed": data["passed"],
            "max_step_risk": max(ob["max_measured"] for ob in data["obstacles"].values()),
            "goal_reach": data["goal"]["reach"] if data["goal"] else None,
        }
        result["peak_memory_mib"] = max(peaks) / 1024
    result["nlp"] = nlp_sizes(str(path), bound, order)
    paper = PAPER_SECONDS.get(name)
    if paper:
        result["paper_s"] = paper
        result["speedup_vs_paper"] = {"cold": paper / statistics.median(cold), "warm": paper / statistics.median(warm)}
    return result


def horizon_series(path: Path, horizons=HORIZONS, transcriptions=SERIES_TRANSCRIPTIONS) -> dict[str, Any]:
    """Whole warm ``riskplan solve`` processes (each configuration run once to fill the
    compile cache, then timed) for growing horizons (dt = total time / T), per
    transcription (``auto`` as users run it; a horizon of 40 steps or more starts from the
    10-step plan), and the fitted exponent p of time ~ T^p. A transcription slower than
    ``SKIP_AFTER_S`` is not run at longer horizons."""
    import numpy as np

    text = path.read_text()
    match = re.search(r"horizon: \{steps: (\d+), dt: ([0-9.]+)\}", text)
    if not match:
        raise ValueError(f"{path}: no 'horizon: {{steps: N, dt: X}}' line to scale")
    total = int(match.group(1)) * float(match.group(2))
    rows = []
    slow: set[str] = set()
    with tempfile.TemporaryDirectory(prefix="riskplan-horizon-") as tmp:
        work = Path(tmp)
        for T in horizons:
            scaled = work / f"{path.stem}-T{T}.yaml"
            scaled.write_text(text.replace(match.group(0), f"horizon: {{steps: {T}, dt: {total / T!r}}}"))
            for transcription in transcriptions:
                if transcription in slow:
                    rows.append({"steps": T, "transcription": transcription, "seconds": None, "status": "skipped"})
                    continue
                rows.append(_horizon_run(scaled, T, transcription, work))
                if rows[-1]["seconds"] > SKIP_AFTER_S:
                    slow.add(transcription)
    fits: dict[str, float | None] = {}
    for transcription in transcriptions:
        pts = [(r["steps"], r["seconds"]) for r in rows
               if r["transcription"] == transcription and r["seconds"] is not None]
        if len(pts) < 2:
            fits[transcription] = None
            continue
        fits[transcription] = float(np.polyfit(np.log([p[0] for p in pts]), np.log([p[1] for p in pts]), 1)[0])
    return {"problem": path.stem, "total_time": total, "runs": rows, "exponent": fits}


def _horizon_run(problem: Path, steps: int, transcription: str, work: Path) -> dict[str, Any]:
    out = work / f"{problem.stem}-{transcription}.json"
    args = ["solve", str(problem), "-q", "-o", str(out), "--transcription", transcription]
    cache = str(work / "cache")
    _run(args, cache)                       # fills the compile cache (the coarse horizon's too)
    seconds, code, _ = _run(args, cache)
    doc = json.loads(out.read_text()) if out.exists() else {}
    return {"steps": steps, "transcription": transcription, "seconds": seconds, "exit": code,
            "status": doc.get("status", "error"), "iterations": doc.get("iterations"),
            "objective": doc.get("objective"), "solved_with": (doc.get("nlp") or {}).get("transcription"),
            "variables": (doc.get("nlp") or {}).get("variables"),
            "coarse_start": bool((doc.get("coarse") or {}).get("used"))}


def run(problems: list[Path], repeat: int, samples: int, output: Path, horizon: Path | None,
        say=print, bound: str | None = None, order: int | str | None = None) -> dict[str, Any]:
    from riskplan import __version__

    results = []
    with tempfile.TemporaryDirectory(prefix="riskplan-bench-") as tmp:
        work = Path(tmp)
        for path in problems:
            say(f"benchmarking {path.name}")
            results.append(bench_problem(path, repeat, samples, work, bound, order))
    data: dict[str, Any] = {
        "riskplan_version": __version__, "repeat": repeat, "samples": samples, "bound": bound, "order": order,
        "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]},
        "problems": results,
    }
    if horizon is not None:
        say(f"horizon series on {horizon.name}")
        data["horizon"] = horizon_series(horizon)
    output.parent.mkdir(parents=True, exist_ok=True)
    from riskplan.report.files import write_json

    write_json(output, data)
    return data


def table(data: dict[str, Any]):
    from rich.table import Table

    asked = " ".join(f"--{key} {data[key]}" for key in ("bound", "order") if data.get(key) is not None)
    title = f"riskplan bench{' ' + asked if asked else ''} (median of {data['repeat']}; min-max)"
    t = Table(title=title, title_justify="left")
    for col in ("problem", "status", "solve cold s", "solve warm s", "compile s", "NLP build s", "IPOPT s",
                f"verify {data['samples']:,} s", "NLP (auto)", "iters", "peak MiB", "vs paper"):
        t.add_column(col, justify="left" if col in ("problem", "status") else "right")
    for r in data["problems"]:
        cold, warm = r["solve_process_s"]["cold"], r["solve_process_s"]["warm"]
        nlp = r["nlp"][r["transcription"]]
        st = r["stages_s"]
        verify = r.get("verify")
        t.add_row(
            r["problem"], r["status"],
            f"{cold['median']:.2f} ({cold['min']:.2f}-{cold['max']:.2f})",
            f"{warm['median']:.2f} ({warm['min']:.2f}-{warm['max']:.2f})",
            f"{st['cold_compile']['median']:.2f}", f"{st['warm_nlp_build']['median']:.2f}",
            f"{st['warm_solve']['median']:.2f}",
            f"{verify['simulate_s']['median']:.2f}" if verify else "-",
            f"{nlp['variables']} var, {nlp['constraints']} con, J {nlp['jacobian_nnz']}, H {nlp['hessian_nnz']}",
            str(r["iterations"]), f"{r['peak_memory_mib']:.0f}",
            times(r["speedup_vs_paper"]["cold"]) if "speedup_vs_paper" in r else "-",
        )
    return t


def horizon_table(series: dict[str, Any]):
    from rich.table import Table

    fits = ", ".join(f"{k} p = {v:.2f}" if v is not None else f"{k}: too few points"
                     for k, v in series["exponent"].items())
    t = Table(title=f"horizon growth: {series['problem']}, warm solve processes (time ~ T^p: {fits})",
              title_justify="left")
    for col in ("T", "transcription", "seconds", "vs T = 10", "iterations", "solved with", "variables", "status"):
        t.add_column(col, justify="right")
    first = {r["transcription"]: r["seconds"] for r in series["runs"] if r["steps"] == series["runs"][0]["steps"]}
    for r in series["runs"]:
        seconds = "-" if r["seconds"] is None else f"{r['seconds']:.2f}"
        ratio = (f"{r['seconds'] / first[r['transcription']]:.1f}x"
                 if r["seconds"] is not None and first.get(r["transcription"]) else "-")
        how = (r.get("solved_with") or "-") + (" (coarse start)" if r.get("coarse_start") else "")
        t.add_row(str(r["steps"]), r["transcription"], seconds, ratio, str(r.get("iterations")), how,
                  str(r.get("variables")), r["status"])
    return t
