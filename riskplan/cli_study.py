"""The commands that study a problem rather than plan it once: ``compare``, ``sweep``,
``bench`` and ``contour``. Registered on the app of :mod:`riskplan.cli_common`."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from riskplan.arguments import count, count_or_zero
from riskplan.arguments import pair as parse_pair
from riskplan.cli_common import Debug, ProblemArg, Quiet, Samples, Scheduler, Verbose, _settings, app
from riskplan.console import StatusLine, emit_json, err, out, show
from riskplan.errors import InputError
from riskplan.status import Status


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
    bound: Annotated[str | None, typer.Option("--bound", help="Solve with this bound (vp | cantelli | moments) "
                     "instead of each file's, as solve --bound (not the horizon series).",
                     show_default=False)] = None,
    order: Annotated[str | None, typer.Option("--order", help="The moments bound's order (4 | 6 | 8 | auto), "
                     "as solve --order.", show_default=False)] = None,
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
    from riskplan.arguments import order as parse_order
    from riskplan.options import SolveOptions

    ordered = parse_order(order)
    if bound is not None or ordered is not None:  # refused before anything runs, as solve refuses them
        from riskplan.pipeline import with_options
        from riskplan.spec import load_problem

        options = SolveOptions(bound=bound, order=ordered)
        for path in problems:
            try:
                with_options(load_problem(path), options)
            except InputError as error:
                if error.location is not None:
                    raise
                raise InputError(error.message, Location(str(path)), error.hint) from None
    series = None if no_horizon else (horizon or problems[0])
    if output is None:
        import time as clock

        output = Path(f"riskplan-bench-{clock.strftime('%Y%m%d-%H%M%S')}.json")
    data = bench_module.run(list(problems), repeat, samples, output, series, say=settings.say, bound=bound,
                            order=ordered)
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
                         "risk, bound, order, method, mission_risk, horizon.steps, goal.risk, obstacles.NAME.risk.",
                         show_default=False)],
    output: Annotated[str | None, typer.Option("-o", "--output", help="The CSV ('-' for stdout) [default: "
                      "<problem stem>.sweep.csv here].", show_default=False)] = None,
    plot_path: Annotated[str | None, typer.Option("--plot", help="Also draw cost against the first numeric key.",
                         show_default=False)] = None,
    samples: Annotated[int, typer.Option("--samples", "-n", parser=count_or_zero, help="Monte Carlo samples per "
                       "solved point (1e6 accepted; 0: none).")] = 100_000,
    seed: Annotated[int, typer.Option(min=0, help="Random seed of the Monte Carlo.")] = 0,
    jobs: Annotated[int | None, typer.Option("--jobs", "-j", min=1, help="Processes for the points [default: the "
                    "cores, at most 8]; each point then solves its starts in one.", show_default=False)] = None,
    scheduler: Scheduler = None,
    quiet: Quiet = False,
    verbose: Verbose = False,
    debug: Debug = False,
) -> None:
    """Solve the problem over a grid of settings and verify each plan: one CSV row per point."""
    settings = _settings(ctx, quiet, verbose, debug)
    from riskplan import sweep as sweep_module
    from riskplan.report.files import write_atomic

    with StatusLine(err, "sweeping", enabled=not settings.quiet) as status:
        axes, rows = sweep_module.run(problem, settings_, samples, seed, jobs, status.update, scheduler)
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


@app.command()
def compare(
    ctx: typer.Context,
    problem: ProblemArg,
    methods: Annotated[str, typer.Option("--methods", help="Comma-separated: moments, gaussian, scenario.")]
    = "moments,gaussian,scenario",
    samples: Annotated[int, typer.Option("--samples", "-n", parser=count, help="Monte Carlo samples per plan "
                       "(the same samples for every method).")] = 100_000,
    seed: Annotated[int, typer.Option(min=0, help="Random seed of the Monte Carlo.")] = 0,
    scenarios: Annotated[int | None, typer.Option("--scenarios", parser=count, help="The scenario method's "
                         "samples [default: 100].", show_default=False)] = None,
    jobs: Annotated[int | None, typer.Option("--jobs", "-j", min=1, help="Processes for each method's starts.",
                    show_default=False)] = None,
    bound: Annotated[str | None, typer.Option("--bound", help="Bound the moment planner's constraints with this "
                     "(vp | cantelli | moments) instead of the file's.", show_default=False)] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the comparison JSON to stdout.")] = False,
    output: Annotated[str | None, typer.Option("-o", "--output", help="Write the comparison JSON.")] = None,
    quiet: Quiet = False,
    verbose: Verbose = False,
    debug: Debug = False,
) -> None:
    """Plan with every method and verify each plan with the same Monte Carlo: one table."""
    settings = _settings(ctx, quiet, verbose, debug)
    from riskplan import api
    from riskplan import compare as compare_module
    from riskplan.methods import METHODS

    chosen = tuple(m.strip() for m in methods.split(",") if m.strip())
    unknown = [m for m in chosen if m not in METHODS]
    if unknown or not chosen:
        raise InputError(f"--methods: unknown method '{unknown[0] if unknown else methods}'",
                         hint="methods: " + ", ".join(METHODS))
    if bound is not None and "moments" not in chosen:
        raise InputError("--bound sets the moment planner's bound, and --methods leaves it out",
                         hint="add moments to --methods, or drop --bound")
    loaded = api.load_problem(problem)
    with StatusLine(err, "comparing", enabled=not settings.quiet) as status:
        doc = compare_module.run(loaded, chosen, samples, seed, scenarios, jobs, status.update, bound)
    console = emit_json(doc, output, as_json)
    if not settings.quiet:
        show(console, compare_module.table(doc), 190)
        if output:
            console.print(f"wrote {output}", markup=False)
