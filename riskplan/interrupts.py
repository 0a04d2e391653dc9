"""Ctrl-C that CasADi cannot swallow.

Python's handler raises KeyboardInterrupt in the main thread at its next bytecode; while
CasADi builds or evaluates a graph, that can be inside one of its calls, which absorbs the
exception and carries on (measured: a 320-step multiple-shooting solve interrupted while its
NLP was being built ran to the end and exited 0). So the signal is also recorded here, and
:func:`check` raises at the boundaries of the stages (after building a program, after each
IPOPT run, before anything is written)."""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from typing import Any

_seen: list[int] = []


def handler(signum: int, frame: Any) -> None:
    _seen.append(signum)
    raise KeyboardInterrupt


def receives() -> bool:
    """Whether this thread gets Ctrl-C: the main thread, unless SIGINT is ignored (a worker
    process, whose Ctrl-C is its parent's)."""
    return (threading.current_thread() is threading.main_thread()
            and signal.getsignal(signal.SIGINT) is not signal.SIG_IGN)


def install() -> None:
    """Record Ctrl-C for the rest of the process (the command line)."""
    _seen.clear()
    if receives():
        signal.signal(signal.SIGINT, handler)


@contextlib.contextmanager
def recording() -> Iterator[None]:
    """Record Ctrl-C while the block runs, raise at its end one that CasADi absorbed, and
    put the previous handler back: each IPOPT run, and the Python API's solve and verify (so
    that a notebook's Ctrl-C while CasADi builds is not lost). Elsewhere than in a thread that
    :func:`receives` Ctrl-C, nothing is installed."""
    if not receives():
        yield
        return
    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield
        check()
    finally:
        _seen.clear()  # a Ctrl-C that already raised must not stop the next call
        signal.signal(signal.SIGINT, previous if previous is not None else signal.default_int_handler)


def pending() -> bool:
    """Whether Ctrl-C came since the last check (without forgetting it)."""
    return bool(_seen)


def check() -> None:
    """Raise KeyboardInterrupt if Ctrl-C came since the last check (and forget it)."""
    if _seen:
        _seen.clear()
        raise KeyboardInterrupt
