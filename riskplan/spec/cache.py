"""Validated problems kept on disk: a file that validated before, unchanged, is read back as its
:class:`~riskplan.spec.problem.Problem` without pydantic's models (whose import and schema
building are most of what loading a problem costs a short process such as ``verify``).

An entry is keyed by the file's path as given, the SHA-256 of its bytes, riskplan's version and
a hash of riskplan's own source (so an edited riskplan never reads an entry it did not write);
it lives in ``<cache>/problems/`` and at most ``KEEP`` entries are kept, the least recently used
going first. Only valid problems are kept: every error is found by validating again.
"""

from __future__ import annotations

import contextlib
import hashlib
from pathlib import Path
from typing import Any

from riskplan.cachedir import cache_dir, read_entry, source_hash, write_entry

#: entries kept (a few kilobytes each)
KEEP = 256
FORMAT = 1


def _entry(path: str | Path, sha256: str) -> Path:
    """Where the entry of the file at ``path`` whose text has the SHA-256 ``sha256`` is."""
    from riskplan import __version__

    key = hashlib.sha256(f"{FORMAT}|{__version__}|{source_hash()}|{path}|{sha256}".encode()).hexdigest()[:32]
    return cache_dir() / "problems" / f"{key}.pkl"


def validated(path: str | Path, text: str) -> Any | None:
    """The problem validated before from the file at ``path`` whose text is ``text`` now, or
    None."""
    from riskplan.spec.problem import Problem

    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    problem = read_entry(_entry(path, digest), Problem)
    return problem if problem is not None and problem.sha256 == digest else None


def remember(path: str | Path, problem: Any) -> None:
    """Keep ``problem``, validated from the file at ``path`` (keyed by the hash of the text it
    was validated from; silently not kept where the cache cannot be written: it is only slower)."""
    entry = _entry(path, problem.sha256)
    if write_entry(entry, problem):
        with contextlib.suppress(OSError):
            _prune(entry.parent, entry)


def _prune(folder: Path, keep: Path) -> None:
    entries = []
    for path in folder.glob("*.pkl"):
        with contextlib.suppress(OSError):
            entries.append((path.stat().st_mtime, path))
    for _, path in sorted(entries)[: max(len(entries) - KEEP, 0)]:
        if path != keep:
            with contextlib.suppress(OSError):
                path.unlink()
