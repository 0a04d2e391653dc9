"""The ``riskplan`` command: thin over :mod:`riskplan.pipeline`.

Exit codes are guaranteed by :func:`main`, the only entry point: 0
success, 1 verification failed, 2 invalid input or usage, 3 nothing certifiable, 4 solver
failure, 5 internal error, 130 interrupted, 141 stdout closed by its reader.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

try:  # typer >= 0.26 vendors click
    from typer._click import exceptions as click_exceptions
except ImportError:  # pragma: no cover - older typer depends on click
    from click import exceptions as click_exceptions  # type: ignore[no-redef]
from riskplan import __version__
from riskplan.arguments import count
from riskplan.arguments import order as parse_order
from riskplan.arguments import pair as parse_pair
from riskplan.console import Settings, StatusLine, closed_pipe, err, out, print_solve, print_verify, show
from riskplan.errors import InputError, RiskplanError
from riskplan.status import Status

app = typer.Typer(
    name="riskplan",
    help="Risk-bounded trajectory optimization for stochastic nonlinear systems "
    "(exact moment propagation + concentration bounds, CasADi/IPOPT, Monte Carlo verification).",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="Print only errors.")]
Verbose = Annotated[bool, typer.Option("--verbose", "-v", help="Solver log to stderr.")]
Debug = Annotated[bool, typer.Option("--debug", help="Show tracebacks of errors.")]


def _settings(ctx: typer.Context, quiet: bool, verbose: bool, debug: bool) -> Settings:
    settings = ctx.find_root().obj
    if not isinstance(settings, Settings):  # the app run by another entry point (typer's test runner)
        settings = ctx.find_root().obj = Settings()
    settings.quiet = settings.quiet or quiet
    settings.verbose = settings.verbose or verbose
    settings.debug = settings.debug or debug
    return settings


def _version(value: bool) -> None:
    if value:
        print(f"riskplan {__version__}")
        raise typer.Exit(0)


@app.callback()
def _root(
    ctx: typer.Context,
    quiet: Quiet = False,
    verbose: Verbose = False,
    debug: Debug = False,
    version: Annotated[bool, typer.Option("--version", callback=_version, is_eager=True,
                                          help="Print the version.")] = False,
) -> None:
    _settings(ctx, quiet, verbose, debug)


ProblemArg = Annotated[Path, typer.Argument(help="Problem file (YAML).", show_default=False, metavar="PROBLEM")]


Samples = Annotated[int, typer.Option("--samples", "-n", parser=count, help="Monte Carlo samples (1e6 and "
                                      "1_000_000 are accepted).")]


@app.command()
def solve(
    ctx: typer.Context,
    problem: ProblemArg,
    output: Annotated[str | None, typer.Option("-o", "--output", help="Solution JSON; '-' for stdout. "
                      "Default: <problem stem>.solution.json here.")] = None,
    csv: Annotated[str | None, typer.Option("--csv", help="Also write the trajectory CSV; '-' for stdout "
                   "(not together with -o -).")] = None,
    transcription: Annotated[str, typer.Option(help="auto | single | multiple")] = "auto",
    min_risk: Annotated[bool, typer.Option("--min-risk", help="Find the smallest certifiable risk levels "
                        "instead of failing.")] = False,
    no_cache: Annotated[bool, typer.Option("--no-cache", help="Recompile, ignoring the compile cache.")] = False,
    max_iter: Annotated[int, typer.Option("--max-iter", min=1, help="IPOPT iteration limit.")] = 1000,
    starts: Annotated[int | None, typer.Option("--starts", min=1, help="Starting points for the main solve "
                      "[default: one per way round the obstacles the straight path crosses, at most 8; "
                      "else 1]", show_default=False)] = None,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Seed of the random starts.")] = 0,
    bound: Annotated[str | None, typer.Option("--bound", help="Bound every chance constraint with this "
                     "(vp | cantelli | moments) instead of the file's.", show_default=False)] = None,
    order: Annotated[str | None, typer.Option("--order", help="The moments bound's number of moments of q "
                     "(4 | 6 | 8 | auto) instead of the file's.", show_default=False)] = None,
    jobs: Annotated[int | None, typer.Option("--jobs", "-j", min=1, help="Processes for the starts "
                    "[default: the cores, at most 8]; the plan does not depend on it.",
                    show_default=False)] = None,
    coarse: Annotated[bool, typer.Option("--coarse/--no-coarse", help="Start a horizon of 40 steps or more "
                      "from the plan of the same problem in 10 steps.")] = True,
    quiet: Quiet = False,
    verbose: Verbose = False,
    debug: Debug = False,
) -> None:
    """Plan: validate, compile the moment NLP, solve it with IPOPT, write the solution."""
    settings = _settings(ctx, quiet, verbose, debug)
    if transcription not in ("auto", "single", "multiple"):
        raise InputError(f"--transcription must be auto, single or multiple (got '{transcription}')")
    if output == "-" and csv == "-":
        raise InputError("-o - and --csv - both ask for stdout: two documents on one stream",
                         hint="write one of them to a file")
    from riskplan import api

    with StatusLine(err, "compiling", enabled=not settings.quiet) as status:
        solution = api.solve(api.load_problem(problem), transcription=transcription, min_risk=min_risk,
                             max_iter=max_iter, starts=starts, seed=seed, jobs=jobs, bound=bound,
                             order=parse_order(order), cache=not no_cache, coarse=coarse, verbose=settings.verbose,
                             progress=status.update if status.enabled else None)
    print_solve(solution.run, settings, output, csv, min_risk)


@app.command()
def verify(
    ctx: typer.Context,
    problem: ProblemArg,
    solution: Annotated[Path, typer.Argument(help="Solution JSON (only 'controls' is needed); '-' reads "
                                             "it from stdin.", metavar="SOLUTION")],
    samples: Samples = 1_000_000,
    seed: Annotated[int, typer.Option(min=0, help="Random seed.")] = 0,
    strict: Annotated[bool, typer.Option("--strict", help="Judge by the upper confidence limit.")] = False,
    output: Annotated[str | None, typer.Option("-o", "--output", help="Write the report JSON.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the report JSON to stdout.")] = False,
    quiet: Quiet = False,
    verbose: Verbose = False,
    debug: Debug = False,
) -> None:
    """Simulate the true stochastic system and compare measured risks with their bounds."""
    settings = _settings(ctx, quiet, verbose, debug)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from riskplan import pipeline

    # refreshed by each finished chunk, not by a thread of its own: the simulation forks
    # its workers only from a process without other threads
    progress = Progress(TextColumn("simulating"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                        console=err, transient=True, disable=settings.quiet, auto_refresh=False)

    def advance(n: int) -> None:
        progress.advance(task, n)
        progress.refresh()

    from riskplan import api
    from riskplan.report.solution import read_json

    plan = api.load_problem(problem)
    document = read_json(solution)
    with progress:
        task = progress.add_task("samples", total=samples)
        report = pipeline.verify_problem(plan, document, samples, seed, strict, advance, str(solution))
    print_verify(report, settings, output, as_json)


@app.command()
def check(
    ctx: typer.Context,
    problem: ProblemArg,
    quiet: Quiet = False,
    verbose: Verbose = False,
    debug: Debug = False,
) -> None:
    """Validate and compile without solving; print the sizes of the moment system and the
    NLP (with --verbose, every moment carried), and warn about likely mistakes."""
    settings = _settings(ctx, quiet, verbose, debug)
    from riskplan import pipeline
    from riskplan.report.tables import check_table

    info = pipeline.check_file(problem, basis=settings.verbose)
    warnings = info.pop("warnings")
    basis = info.pop("basis", None)
    if not settings.quiet:
        show(out, check_table(info))
        if basis is not None:
            out.print("moments carried: " + ", ".join(f"E[{m}]" for m in basis), markup=False)
        out.print("valid: compiles to an exact moment system")
    for warning in warnings:
        settings.say(f"warning: {warning}")


@app.command()
def plot(
    ctx: typer.Context,
    problem: ProblemArg,
    solution: Annotated[Path, typer.Argument(help="Solution JSON.", metavar="SOLUTION")],
    output: Annotated[str | None, typer.Option("-o", "--output", help="Image file (PNG, PDF, SVG) [default: "
                      "<problem stem>.png here].", show_default=False)] = None,
    samples: Annotated[int, typer.Option("--samples", "-n", min=1, help="Monte Carlo samples drawn.")] = 2000,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the Monte Carlo samples.")] = 0,
    quiet: Quiet = False,
    verbose: Verbose = False,
    debug: Debug = False,
) -> None:
    """Draw a plan: expected path, obstacles, goal, Monte Carlo samples (snapshots over time)."""
    settings = _settings(ctx, quiet, verbose, debug)
    from riskplan import pipeline

    output = output or f"{problem.stem}.png"
    pipeline.plot_file(problem, solution, output, samples, seed)
    settings.say(f"wrote {output}")


@app.command()
def bench(
    ctx: typer.Context,
    problems: Annotated[list[Path] | None, typer.Argument(help="Problem files (default: the shipped "
                        "planning problems).")] = None,
    repeat: Annotated[int, typer.Option("--repeat", min=1, help="Runs per measurement.")] = 3,
    samples: Samples = 1_000_000,
    output: Annotated[Path | None, typer.Option("-o", "--output", help="Results JSON [default: "
                      "riskplan-bench-<date>-<time>.json here, a new file each run].", show_default=False)] = None,
    horizon: Annotated[Path | None, typer.Option("--horizon", help="Problem for the horizon series.")] = None,
    no_horizon: Annotated[bool, typer.Option("--no-horizon", help="Skip the horizon series.")] = False,
    quiet: Quiet = False,
    verbose: Verbose = False,
    debug: Debug = False,
) -> None:
    """Time every stage of every problem (cold and warm processes), verify, NLP sizes, memory."""
    settings = _settings(ctx, quiet, verbose, debug)
    from riskplan import bench as bench_module

    root = Path(__file__).resolve().parent.parent / "problems"
    if not problems:
        problems = [root / f"{n}.yaml" for n in ("underwater_feasible", "aerial", "ground_vehicle", "underwater")]
        problems = [p for p in problems if p.exists()]
        if not problems:
            raise InputError("no problem files given and none shipped beside the package")
    from riskplan.errors import Location

    for path in problems:
        if not path.exists():
            raise InputError("file not found", Location(str(path)))
    series = None if no_horizon else (horizon or problems[0])
    if output is None:
        import time as clock

        output = Path(f"riskplan-bench-{clock.strftime('%Y%m%d-%H%M%S')}.json")
    data = bench_module.run(list(problems), repeat, samples, output, series, say=settings.say)
    if not settings.quiet:
        show(out, bench_module.table(data), 190)
        if "horizon" in data:
            show(out, bench_module.horizon_table(data["horizon"]))
        out.print(f"wrote {output}", markup=False)


@app.command()
def sweep(
    ctx: typer.Context,
    problem: ProblemArg,
    settings_: Annotated[list[str], typer.Option("--set", help="key=value1,value2 (repeat for a grid); keys: "
                         "risk, bound, mission_risk, horizon.steps, goal.risk, obstacles.NAME.risk.",
                         show_default=False)],
    output: Annotated[str | None, typer.Option("-o", "--output", help="The CSV ('-' for stdout) [default: "
                      "<problem stem>.sweep.csv here].", show_default=False)] = None,
    plot_path: Annotated[str | None, typer.Option("--plot", help="Also draw cost against the first numeric key.",
                         show_default=False)] = None,
    samples: Annotated[int, typer.Option("--samples", "-n", min=0, help="Monte Carlo samples per solved point "
                       "(0: none).")] = 100_000,
    seed: Annotated[int, typer.Option(min=0, help="Random seed of the Monte Carlo.")] = 0,
    jobs: Annotated[int | None, typer.Option("--jobs", "-j", min=1, help="Processes for the points [default: the "
                    "cores, at most 8]; each point then solves its starts in one.", show_default=False)] = None,
    quiet: Quiet = False,
    verbose: Verbose = False,
    debug: Debug = False,
) -> None:
    """Solve the problem over a grid of settings and verify each plan: one CSV row per point."""
    settings = _settings(ctx, quiet, verbose, debug)
    from riskplan import sweep as sweep_module
    from riskplan.report.files import write_atomic

    with StatusLine(err, "sweeping", enabled=not settings.quiet) as status:
        axes, rows = sweep_module.run(problem, settings_, samples, seed, jobs, status.update)
    text = sweep_module.rows_csv(axes, rows)
    if output == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        target = output or f"{problem.stem}.sweep.csv"
        write_atomic(target, text)
        settings.say(f"wrote {target}")
    if plot_path:
        sweep_module.plot(axes, rows, plot_path, f"{problem.stem}: cost against {axes[0].key}")
        settings.say(f"wrote {plot_path}")
    solved = sum(1 for r in rows if r.get("status") == Status.SOLVED)
    settings.say(f"{len(rows)} points: {solved} solved")


@app.command()
def contour(
    ctx: typer.Context,
    problem: ProblemArg,
    risk: Annotated[str, typer.Option("--risk", help="Risk levels, comma-separated.")] = "0.05,0.1,0.2",
    output: Annotated[str, typer.Option("-o", "--output", help="Image file.")] = "contour.png",
    axes: Annotated[str | None, typer.Option("--axes", help="Two states 'x1,x2' (default: the first two).")] = None,
    xlim: Annotated[str, typer.Option("--xlim", help="low,high of the first axis.")] = "-1,1",
    ylim: Annotated[str, typer.Option("--ylim", help="low,high of the second axis.")] = "-1,1",
    resolution: Annotated[int, typer.Option("--resolution", min=10, max=2000, help="Grid points per axis.")] = 200,
    obstacle: Annotated[str | None, typer.Option("--obstacle", help="Obstacle name (default: the first).")] = None,
    time: Annotated[float, typer.Option("--t", help="Time t for moving obstacles.")] = 0.0,
    quiet: Quiet = False,
    verbose: Verbose = False,
    debug: Debug = False,
) -> None:
    """Risk contours of a deterministic state: true safe set vs VP- and Cantelli-certified sets."""
    settings = _settings(ctx, quiet, verbose, debug)
    from riskplan.report.plots import plot_contours
    from riskplan.spec import load_scene
    from riskplan.verify.contour import risk_contours

    try:
        levels = [float(x) for x in risk.split(",")]
    except ValueError:
        raise InputError(f"--risk takes comma-separated numbers (got '{risk}')") from None
    if not levels or not all(0 < x < 1 for x in levels):
        raise InputError(f"--risk levels must lie in (0, 1) (got '{risk}')")
    pair = tuple(a.strip() for a in axes.split(",")) if axes else None
    spec = load_scene(problem)
    result = risk_contours(spec, levels, pair, parse_pair(xlim, "--xlim"), parse_pair(ylim, "--ylim"),
                           resolution, obstacle, time)
    plot_contours(result, output, title=f"{spec.name}: {result['obstacle']}, true risk "
                  f"{result['true_risk_method'].split(' (')[0]}")
    if not settings.quiet:
        for level in levels:
            true_safe = (result["true_risk"] <= level).mean()
            vp = (result["vp"] <= level).mean()
            ca = (result["cantelli"] <= level).mean()
            out.print(f"risk {level:g}: share of the grid safe {true_safe:.3f} (true), certified "
                      f"{vp:.3f} (VP), {ca:.3f} (Cantelli)")
        settings.say(f"wrote {output}")


def main(argv: list[str] | None = None) -> None:
    """Run the CLI and exit with a code of the contract, whatever happens."""
    args = sys.argv[1:] if argv is None else argv
    settings = Settings(debug="--debug" in args)
    command = typer.main.get_command(app)
    code = 0
    try:
        returned = command.main(args=args, prog_name="riskplan", standalone_mode=False, obj=settings)
        if isinstance(returned, int) and not isinstance(returned, bool):
            code = returned  # typer returns Exit codes (130 for Ctrl-C) in this mode
            if code == 130:
                err.print("interrupted", markup=False)
    except typer.Exit as exc:
        code = exc.exit_code
    except click_exceptions.UsageError as exc:
        if settings.debug:
            raise
        hint = f"\nTry '{exc.ctx.command_path} --help'." if exc.ctx is not None else ""
        err.print(f"error: {exc.format_message()}{hint}", markup=False)
        code = 2
    except click_exceptions.ClickException as exc:
        err.print(f"error: {exc.format_message()}", markup=False)
        code = 2
    except typer.Abort:
        err.print("interrupted", markup=False)
        code = 130
    except KeyboardInterrupt:
        err.print("interrupted", markup=False)
        code = 130
    except BrokenPipeError:
        code = closed_pipe()
    except RiskplanError as exc:
        if settings.debug:
            err.print_exception()
        err.print(f"error: {exc}" if exc.exit_code == 2 else str(exc), markup=False)
        code = exc.exit_code
    except Exception as exc:  # a bug: one line, traceback only with --debug
        if settings.debug:
            err.print_exception()
        err.print(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug)", markup=False)
        code = 5
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        code = closed_pipe()
    raise SystemExit(code)
