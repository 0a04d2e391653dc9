"""What the command line prints and how: rich consoles that leave a closed pipe to the
caller, the run's settings, a status line without a thread, and the outputs of ``solve``
and ``verify``."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any

from rich.console import Console

from riskplan.errors import SolverFailure, VerificationFailed
from riskplan.status import Status


class PipeConsole(Console):
    """rich's console, but a closed pipe is left to :func:`main` (rich exits 1 itself), and
    a message to a pipe or a file is one line as written: wrapped at the console's 80
    columns, a path in an error broke mid-name ("two.yam l:6") for grep and for the
    scripts reading it."""

    def on_broken_pipe(self) -> None:
        raise BrokenPipeError

    def print(self, *objects: Any, **kwargs: Any) -> None:
        if not self.is_terminal and all(isinstance(o, str) for o in objects):
            kwargs.setdefault("soft_wrap", True)
        super().print(*objects, **kwargs)


err = PipeConsole(stderr=True, highlight=False)
out = PipeConsole(highlight=False)


@dataclass
class Settings:
    """The global options of one run, created by :func:`main` and carried by typer's context
    (``ctx.obj``); a subcommand's own ``-q``/``-v``/``--debug`` add to them."""

    quiet: bool = False
    verbose: bool = False
    debug: bool = False

    def say(self, message: str) -> None:
        if not self.quiet:
            err.print(message, markup=False)


class StatusLine:
    """A spinner line on stderr, redrawn when its text changes. It runs no refresh thread,
    so the solver may fork its worker processes while it shows."""

    def __init__(self, console: Console, text: str, enabled: bool = True):
        self.console, self.text, self.enabled = console, text, enabled
        self.live: Any = None

    def __enter__(self) -> StatusLine:
        if self.enabled:
            from rich.live import Live
            from rich.spinner import Spinner

            self.live = Live(Spinner("dots", self.text), console=self.console, auto_refresh=False, transient=True)
            self.live.start(refresh=True)
        return self

    def update(self, text: str) -> None:
        if self.live is not None:
            from rich.spinner import Spinner

            self.live.update(Spinner("dots", text), refresh=True)

    def __exit__(self, *exc: object) -> None:
        if self.live is not None:
            self.live.stop()


def show(console: Console, table, wide: int = 120) -> None:
    """Tables in logs and pipes get a readable width; terminals keep theirs."""
    if console.is_terminal:
        console.print(table)
        return
    narrow = console.width
    console.width = max(narrow, wide)
    try:
        console.print(table)
    finally:
        console.width = narrow


def print_solve(run: Any, settings: Settings, output: str | None, csv: str | None, min_risk: bool) -> None:
    """Write the outputs of ``solve`` and say what happened; raise the exit code's error."""
    from riskplan import pipeline
    from riskplan.minrisk import describe_min_risk
    from riskplan.report.files import dumps
    from riskplan.report.tables import solve_table

    pipeline.write_solve_outputs(run, output, csv)
    if output == "-":
        sys.stdout.write(dumps(run.document))
        sys.stdout.flush()
    elif csv == "-" and run.csv is not None:
        sys.stdout.write(run.csv)
        sys.stdout.flush()
    console = err if "-" in (output, csv) else out
    if not settings.quiet:
        show(console, solve_table(run.document, run.problem))
        for path in run.written:
            console.print(f"wrote {path}", markup=False)
    for note in run.notes:
        settings.say(note)
    for note in run.document.get("notes", []):
        settings.say(f"note: {note}")
    for warning in run.document.get("warnings", []):
        settings.say(f"warning: {warning}")
    solved = run.document["status"] == Status.SOLVED
    if solved and not settings.quiet:
        console.print(run.result.message, markup=False)
    if min_risk:
        if not settings.quiet:
            if not solved:
                console.print(run.result.message, markup=False)
            for line in describe_min_risk(run.document["min_risk"]):
                console.print(line, markup=False)
        if not run.document["min_risk"].get("converged", True):
            raise SolverFailure("--min-risk: the search did not converge")
        return
    pipeline.raise_for_status(run)


def emit_json(document: Any, output: str | None, as_json: bool) -> Console:
    """Write ``document`` to ``output`` (if given) and to stdout with ``as_json``; returns the
    console for the human-readable rest (stderr when stdout carries the JSON)."""
    from riskplan.report.files import dumps, write_json

    if output:
        write_json(output, document)
    if as_json:
        sys.stdout.write(dumps(document))
        sys.stdout.flush()
    return err if as_json else out


def print_verify(report: dict[str, Any], settings: Settings, output: str | None, as_json: bool) -> None:
    """Write the report of ``verify`` and say what it found; raise if it failed."""
    from riskplan.report.tables import tightness_line, verify_table

    console = emit_json(report, output, as_json)
    if not settings.quiet:
        show(console, verify_table(report))
        console.print(tightness_line(report["tightness"]), markup=False)
        for warning in report.get("warnings", []):
            console.print(f"[yellow]warning:[/] {warning}")
        for note in report.get("notes", []):
            console.print(f"note: {note}", markup=False)
        if output:
            console.print(f"wrote {output}", markup=False)
        if report["passed"]:
            console.print("[green]passed:[/] every measured risk is within its bound")
    if not report["passed"]:
        raise VerificationFailed("verification failed: " + "; ".join(report["failures"]))


def closed_pipe() -> int:
    """The reader of stdout went away (``| head -1``): stop quietly, as a tool killed by
    SIGPIPE would (exit 141); stdout goes to /dev/null so that Python's own flush at exit
    does not complain."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    return 141
