"""YAML loading that remembers where every node is, so errors can name a line."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from riskplan.errors import InputError, Location

PathKey = tuple[str | int, ...]

#: the most YAML nodes a file may expand to (aliases counted at every use): a problem file
#: has hundreds; anchors and aliases that nest into millions are refused before anything
#: walks them
MAX_NODES = 100_000
#: the deepest nesting accepted
MAX_DEPTH = 64


def format_path(path: PathKey) -> str:
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


@dataclass
class Document:
    """A loaded problem file: its data, its text's hash, and a line for each node."""

    data: Any
    file: str
    sha256: str
    lines: dict[PathKey, int] = field(default_factory=dict)

    def line(self, path: PathKey) -> int | None:
        """The line of ``path``, or of its nearest ancestor present in the file."""
        path = tuple(path)
        while True:
            if path in self.lines:
                return self.lines[path]
            if not path:
                return None
            path = path[:-1]

    def locate(self, path: PathKey) -> Location:
        return Location(self.file, format_path(path) or None, self.line(path))


def load_text(text: str, file: str = "<problem>") -> Document:
    """The YAML ``text`` as a :class:`Document` (PyYAML is imported here, not where a
    validated problem is only read back: see :mod:`riskplan.spec.cache`)."""
    from riskplan.spec.yamltext import parse

    return parse(text, file)


def read_file(path: str | Path) -> str:
    """The text of the problem file at ``path`` (errors name it and say what is wrong)."""
    if str(path) == "-":
        raise InputError("a problem is read from a file, not from standard input", Location("-"),
                         "save it to a file and give its path ('-' reads the solution of verify)")
    path = Path(path)
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("file not found", Location(str(path))) from None
    except IsADirectoryError:
        raise InputError("is a directory, not a problem file", Location(str(path))) from None
    except UnicodeDecodeError:
        raise InputError("is not UTF-8 text", Location(str(path))) from None
    except OSError as exc:
        raise InputError(f"cannot be read: {exc.strerror}", Location(str(path))) from None


def load_file(path: str | Path) -> Document:
    return load_text(read_file(path), str(path))
