"""YAML loading that remembers where every node is, so errors can name a line."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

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


def _expanded_size(node: yaml.Node, file: str) -> int:
    """How many nodes ``node`` expands to, each alias counted at every use; computed on the
    node graph with a memo (so an alias bomb costs one pass over its distinct nodes), and
    refused past MAX_NODES or MAX_DEPTH."""
    memo: dict[int, int] = {}

    def size(n: yaml.Node, depth: int) -> int:
        if depth > MAX_DEPTH:
            raise InputError(f"the file nests deeper than {MAX_DEPTH} levels",
                             Location(file, None, n.start_mark.line + 1),
                             "a problem file needs a few levels; look for runaway anchors or brackets")
        key = id(n)
        if key in memo:
            return memo[key]
        memo[key] = MAX_NODES + 1  # a node that contains itself expands without end
        if isinstance(n, yaml.MappingNode):
            total = 1 + sum(size(k, depth + 1) + size(v, depth + 1) for k, v in n.value)
        elif isinstance(n, yaml.SequenceNode):
            total = 1 + sum(size(item, depth + 1) for item in n.value)
        else:
            total = 1
        memo[key] = min(total, MAX_NODES + 1)
        return memo[key]

    total = size(node, 0)
    if total > MAX_NODES:
        raise InputError(f"the file expands to more than {MAX_NODES:,} YAML nodes (anchors and aliases counted at "
                         "every use)", Location(file), "a problem file has a few hundred: write the repeated parts out "
                         "or shorten them")
    return total


def _record_lines(node: yaml.Node, path: PathKey, lines: dict[PathKey, int]) -> None:
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else str(key_node.value)
            lines[path + (key,)] = key_node.start_mark.line + 1
            _record_lines(value_node, path + (key,), lines)
            lines[path + (key,)] = key_node.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            _record_lines(item, path + (index,), lines)


_BaseLoader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when built with it


class _UniqueKeyLoader(_BaseLoader):
    """SafeLoader that refuses duplicate keys instead of silently keeping the last."""

    def construct_mapping(self, node, deep=False):
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None,
                    f"duplicate key '{key}' (first on line {seen[key]})",
                    key_node.start_mark,
                )
            seen[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


def load_text(text: str, file: str = "<problem>") -> Document:
    digest = hashlib.sha256(text.encode("utf-8")).hexdigest()
    try:
        loader = _UniqueKeyLoader(text)
        try:
            node = loader.get_single_node()
            if node is not None:
                _expanded_size(node, file)
            data = loader.construct_document(node) if node is not None else None
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        what = exc.problem or str(exc)
        if exc.context and exc.context not in what:
            what = f"{exc.context}; {what}"
        raise InputError(
            f"YAML syntax error: {what}",
            Location(file, None, line),
            "check indentation and quoting near that line",
        ) from None
    except yaml.YAMLError as exc:
        raise InputError(f"YAML error: {exc}", Location(file)) from None
    if data is None:
        raise InputError("the file is empty", Location(file), "see problems/ for examples")
    if not isinstance(data, dict):
        raise InputError(
            f"the top level must be a mapping of keys (name:, horizon:, states:, ...), "
            f"not a {type(data).__name__}",
            Location(file, None, 1),
        )
    lines: dict[PathKey, int] = {}
    if node is not None:
        _record_lines(node, (), lines)
    return Document(data=data, file=file, sha256=digest, lines=lines)


def load_file(path: str | Path) -> Document:
    if str(path) == "-":
        raise InputError("a problem is read from a file, not from standard input", Location("-"),
                         "save it to a file and give its path ('-' reads the solution of verify)")
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("file not found", Location(str(path))) from None
    except IsADirectoryError:
        raise InputError("is a directory, not a problem file", Location(str(path))) from None
    except UnicodeDecodeError:
        raise InputError("is not UTF-8 text", Location(str(path))) from None
    except OSError as exc:
        raise InputError(f"cannot be read: {exc.strerror}", Location(str(path))) from None
    return load_text(text, str(path))
