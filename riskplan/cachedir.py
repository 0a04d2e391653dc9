"""riskplan's cache directory: the user's cache directory for riskplan, or
``RISKPLAN_CACHE_DIR``. The compile cache keeps its entries at the top, the Monte Carlo's
compiled kernels in ``native/``."""

from __future__ import annotations

import contextlib
import hashlib
import os
import pickle
from functools import lru_cache
from pathlib import Path
from typing import Any


def cache_dir() -> Path:
    override = os.environ.get("RISKPLAN_CACHE_DIR")
    if override:
        return Path(override)
    from platformdirs import user_cache_dir

    return Path(user_cache_dir("riskplan"))


def read_entry(path: Path, kind: type) -> Any | None:
    """The object pickled at ``path`` if it is a ``kind`` (and the entry touched: used now,
    the last to go when a cache is pruned), else None: a missing, unreadable or foreign
    entry is a miss."""
    try:
        with open(path, "rb") as handle:
            value = pickle.load(handle)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError, TypeError, ValueError):
        return None
    if not isinstance(value, kind):
        return None
    with contextlib.suppress(OSError):
        os.utime(path)
    return value


def write_entry(path: Path, value: Any) -> bool:
    """``value`` pickled to ``path`` through a temporary file and a rename (processes that
    write the same entry at once leave one whole file); False where it cannot be written (a
    cache that cannot be written is only slower)."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp")
        with open(tmp, "wb") as handle:
            pickle.dump(value, handle, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)
    except (OSError, pickle.PicklingError):
        return False
    return True


@lru_cache(maxsize=8)
def source_hash(parts: tuple[str, ...] = (".",)) -> str:
    """SHA-256 of riskplan's source files under ``parts`` (folders or files, relative to the
    package; read once per process, a few milliseconds): a cache key part that changes with
    the code an entry depends on."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for part in parts:
        path = root / part
        for file in sorted(path.rglob("*.py")) if path.is_dir() else [path]:
            digest.update(str(file.relative_to(root)).encode())
            digest.update(file.read_bytes())
    return digest.hexdigest()
