"""The compile cache: compiled moment systems keyed by the problem's content, the riskplan
version and a hash of the compiler's own source (so that an edited compiler never reads a
stale entry), in the user's cache directory (``RISKPLAN_CACHE_DIR`` overrides it).

Entries are written atomically; an unreadable entry is ignored and rebuilt. The cache keeps
at most ``LIMIT_MB`` megabytes (``RISKPLAN_CACHE_MB`` overrides it): where a new entry takes
it over, the entries least recently used go.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from pathlib import Path

from riskplan import __version__
from riskplan.cachedir import cache_dir, read_entry, source_hash, write_entry
from riskplan.compile.model import CompiledSystem

FORMAT = 2
#: the cache's size limit in megabytes (``RISKPLAN_CACHE_MB`` overrides it)
LIMIT_MB = 2048
#: the modules whose code decides what a compiled system holds
COMPILER_SOURCES = ("compile", "distributions", "moments.py", "spec/expressions.py", "spec/problem.py")


def compiler_hash() -> str:
    """SHA-256 of the compiler's source files (read once per process, about a millisecond)."""
    global _COMPILER_HASH
    if _COMPILER_HASH is None:
        _COMPILER_HASH = source_hash(COMPILER_SOURCES)
    return _COMPILER_HASH


_COMPILER_HASH: str | None = None


def cache_key(sha256: str, options: str = "") -> str:
    text = f"{FORMAT}|{__version__}|{compiler_hash()}|{sha256}|{options}"
    return hashlib.sha256(text.encode()).hexdigest()[:32]


def limit_bytes() -> int:
    """The size limit (an unreadable ``RISKPLAN_CACHE_MB`` counts as unset)."""
    try:
        megabytes = float(os.environ.get("RISKPLAN_CACHE_MB", LIMIT_MB))
    except ValueError:
        megabytes = LIMIT_MB
    return int(max(megabytes, 0.0) * 2**20)


def load(key: str) -> CompiledSystem | None:
    return read_entry(cache_dir() / f"{key}.pkl", CompiledSystem)


def prune(folder: Path, keep: Path) -> None:
    """Remove the entries least recently used (written or loaded) until ``folder`` is within
    the size limit; never ``keep``, the entry just written. The Monte Carlo's compiled
    kernels (``native/``, touched when loaded) count and go the same way."""
    entries = []
    for path in [*folder.glob("*.pkl"), *folder.glob("native/*")]:
        with contextlib.suppress(OSError):
            stat = path.stat()
            if path.is_file():
                entries.append((stat.st_mtime, stat.st_size, path))
    total, limit = sum(size for _, size, _ in entries), limit_bytes()
    for _, size, path in sorted(entries):
        if total <= limit:
            break
        if path != keep:
            with contextlib.suppress(OSError):
                path.unlink()
                total -= size


def store(key: str, system: CompiledSystem) -> None:
    entry = cache_dir() / f"{key}.pkl"
    if write_entry(entry, system):
        with contextlib.suppress(OSError):
            prune(entry.parent, entry)


def compiled(problem, use_cache: bool = True, max_basis: int | None = None) -> tuple[CompiledSystem, bool]:
    """The compiled system of ``problem`` and whether it came from the cache; compiling with
    ``max_basis`` (InputError where the closure needs more moments), a cached system larger
    than that is not returned either."""
    # everything the compiled moments depend on, not only the file: ``--bound moments`` and a
    # problem changed in Python change them without changing the file
    key = cache_key(problem.fingerprint())
    if use_cache:
        system = load(key)
        if system is not None and (max_basis is None or system.size <= max_basis):
            return system, True
    from riskplan.compile.system import compile_problem

    system = compile_problem(problem) if max_basis is None else compile_problem(problem, max_basis)
    if use_cache:
        store(key, system)
    return system, False
