"""What every ``riskplan`` command shares: the Typer app, the common options and the
settings they set. Commands live in :mod:`riskplan.cli` (planning) and
:mod:`riskplan.cli_study` (studies of a problem: compare, sweep, bench, contour)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from riskplan import __version__
from riskplan.arguments import count
from riskplan.console import Settings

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

Scheduler = Annotated[str | None, typer.Option("--scheduler", help="Run the Monte Carlo on Dask: 'local' (a local "
                      "cluster) or tcp://HOST:PORT; the counts do not depend on it. Needs the dask extra.",
                      show_default=False)]
