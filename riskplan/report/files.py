"""Writing outputs atomically: a temporary file in the same folder, then a rename, so an
interrupted or failed run never leaves a truncated JSON or CSV."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any


def write_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename; the file gets the
    mode any tool's output gets (0666 less the umask: 0644 under umask 022)."""
    from riskplan.errors import InputError, Location

    path = Path(path)
    if path.is_dir():
        raise InputError("is a directory, not a file", Location(str(path)),
                         f"name a file, for example {path / 'out.json'}")
    folder = path.parent if str(path.parent) else Path(".")
    in_the_way = next((f for f in (folder, *folder.parents) if f.exists() and not f.is_dir()), None)
    if in_the_way is not None:
        raise InputError(f"cannot write {path}: {in_the_way} is a file, not a folder", Location(str(path)),
                         "choose a path in a folder you can write to")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except (NotADirectoryError, FileExistsError, PermissionError) as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}", Location(str(path)),
                         "choose a path in a folder you can write to") from None
    try:
        os.chmod(tmp, 0o666 & ~_umask())
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def _umask() -> int:
    mask = os.umask(0o022)  # reading the umask means setting it; put it back at once
    os.umask(mask)
    return mask


def dumps(data: Any) -> str:
    return json.dumps(data, indent=2, allow_nan=False, default=_default) + "\n"


def _default(value: Any) -> Any:
    import numpy as np

    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON serializable: {type(value).__name__}")


def write_json(path: str | Path, data: Any) -> None:
    write_atomic(path, dumps(data))


def failed_path(path: Path) -> Path:
    """Where a failed run's JSON goes when a solved one is in the way: <stem>.failed.json."""
    name = path.name
    for suffix in (".solution.json", ".json"):
        if name.endswith(suffix):
            return path.with_name(name[: -len(suffix)] + ".failed.json")
    return path.with_name(name + ".failed.json")


def is_solved_file(path: Path) -> bool:
    """A solution JSON whose status is solved."""
    from riskplan.status import Status

    try:
        return json.loads(path.read_text(encoding="utf-8")).get("status") == Status.SOLVED
    except (OSError, ValueError, AttributeError):
        return False


def is_solved_csv(path: Path) -> bool:
    """A trajectory CSV without a status column is a solved plan's."""
    try:
        with path.open(encoding="utf-8") as handle:
            header = handle.readline().strip().split(",")
    except (OSError, UnicodeDecodeError):
        return False
    return header[:1] == ["k"] and "status" not in header
