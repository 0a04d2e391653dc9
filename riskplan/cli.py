"""The ``riskplan`` command: thin over :mod:`riskplan.pipeline`.

Exit codes are guaranteed by :func:`main`, the only entry point: 0
success, 1 verification failed, 2 invalid input or usage, 3 nothing certifiable, 4 solver
failure, 5 internal error, 130 interrupted, 141 stdout closed by its reader.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

try:  # typer >= 0.26 vendors click
    from typer._click import exceptions as click_exceptions
except ImportError:  # pragma: no cover - older typer depends on click
    from click import exceptions as click_exceptions  # type: ignore[no-redef]
from riskplan import interrupts
from riskplan.arguments import count
from riskplan.arguments import order as parse_order
from riskplan.cli_common import Debug, ProblemArg, Quiet, Samples, Scheduler, Verbose, _settings, app
from riskplan.console import Settings, StatusLine, closed_pipe, err, out, print_solve, print_verify, show
from riskplan.errors import InputError, RiskplanError


@app.command()
def solve(
    ctx: typer.Context,
    problem: ProblemArg,
    output: Annotated[str | None, typer.Option("-o", "--output", help="Solution JSON; '-' for stdout. "
                      "Default: <problem stem>.solution.json here.")] = None,
    csv: Annotated[str | None, typer.Option("--csv", help="Also write the trajectory CSV; '-' for stdout "
                   "(not together with -o -).")] = None,
    transcription: Annotated[str, typer.Option(help="auto | single | multiple (where multiple certifies no "
                                               "start, single shooting decides)")] = "auto",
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
    method: Annotated[str, typer.Option("--method", help="moments (exact moments, certified) | gaussian "
                      "(linearized covariance) | scenario (sampled scenarios); the last two certify nothing.")]
    = "moments",
    scenarios: Annotated[int | None, typer.Option("--scenarios", parser=count, help="The scenario method's "
                         "samples [default: 100].", show_default=False)] = None,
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
                             order=parse_order(order), cache=not no_cache, coarse=coarse, method=method,
                             scenarios=scenarios, verbose=settings.verbose,
                             progress=status.update if status.enabled else None)
    print_solve(solution.run, settings, output, csv, min_risk)


def _verify_with_bar(plan: Any, document: Any, samples: int, seed: int, strict: bool, source: str,
                     scheduler: str | None) -> dict[str, Any]:
    """The verification with a progress bar on stderr, refreshed by each finished chunk (not
    by a thread of its own: the simulation forks its workers only from a process without
    other threads)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from riskplan import pipeline

    progress = Progress(TextColumn("simulating"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                        console=err, transient=True, auto_refresh=False)

    def advance(n: int) -> None:
        progress.advance(task, n)
        progress.refresh()

    with progress:
        task = progress.add_task("samples", total=samples)
        return pipeline.verify_problem(plan, document, samples, seed, strict, advance, source, scheduler)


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
    scheduler: Scheduler = None,
    quiet: Quiet = False,
    verbose: Verbose = False,
    debug: Debug = False,
) -> None:
    """Simulate the true stochastic system and compare measured risks with their bounds."""
    settings = _settings(ctx, quiet, verbose, debug)
    from riskplan import api, pipeline
    from riskplan.report.reading import read_json

    plan = api.load_problem(problem)
    document = read_json(solution)
    if settings.quiet:  # no bar to draw: rich.progress not imported (16 ms of a verify process)
        report = pipeline.verify_problem(plan, document, samples, seed, strict, None, str(solution), scheduler)
    else:
        report = _verify_with_bar(plan, document, samples, seed, strict, str(solution), scheduler)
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
    from riskplan import inspection
    from riskplan.report.tables import check_table

    info = inspection.check_file(problem, basis=settings.verbose)
    warnings = info.pop("warnings")
    notes = info.pop("notes")
    basis = info.pop("basis", None)
    if not settings.quiet:
        show(out, check_table(info))
        if basis is not None:
            out.print("moments carried: " + ", ".join(f"E[{m}]" for m in basis), markup=False)
        out.print("valid: compiles to an exact moment system")
    for note in notes:
        settings.say(f"note: {note}")
    for warning in warnings:
        settings.say(f"warning: {warning}")


@app.command()
def plot(
    ctx: typer.Context,
    problem: ProblemArg,
    solution: Annotated[Path, typer.Argument(help="Solution JSON.", metavar="SOLUTION")],
    output: Annotated[str | None, typer.Option("-o", "--output", help="Image file (PNG, PDF, SVG) [default: "
                      "<problem stem>.png here].", show_default=False)] = None,
    samples: Annotated[int, typer.Option("--samples", "-n", parser=count, help="Monte Carlo samples drawn.")] = 2000,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the Monte Carlo samples.")] = 0,
    quiet: Quiet = False,
    verbose: Verbose = False,
    debug: Debug = False,
) -> None:
    """Draw a plan: expected path, obstacles, goal, Monte Carlo samples (snapshots over time)."""
    settings = _settings(ctx, quiet, verbose, debug)
    from riskplan import inspection

    output = output or f"{problem.stem}.png"
    inspection.plot_file(problem, solution, output, samples, seed)
    settings.say(f"wrote {output}")


# the study commands register themselves on the same app
from riskplan import cli_study  # noqa: E402,F401


def main(argv: list[str] | None = None) -> None:
    """Run the CLI and exit with a code of the contract, whatever happens."""
    args = sys.argv[1:] if argv is None else argv
    settings = Settings(debug="--debug" in args)
    interrupts.install()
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
