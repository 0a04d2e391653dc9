"""Parsing a problem file's YAML: duplicate keys refused, alias bombs and deep nesting refused
before anything walks them, and the line of every node recorded."""

from __future__ import annotations

import hashlib
from typing import Any

import yaml

from riskplan.errors import InputError, Location
from riskplan.spec.loader import MAX_DEPTH, MAX_NODES, Document, PathKey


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


def parse(text: str, file: str = "<problem>") -> Document:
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


