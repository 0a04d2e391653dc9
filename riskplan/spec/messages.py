"""pydantic's validation errors in the words of the problem file: its keys, lines and what
to write instead."""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError

from riskplan.errors import InputError
from riskplan.spec import expressions as ex
from riskplan.spec.loader import Document, PathKey
from riskplan.spec.schema import (
    DISTRIBUTION_ALIASES,
    DISTRIBUTIONS,
    NO_MOMENTS,
    SUPPORTED_DISTRIBUTIONS,
    field_vocabulary,
)

#: keys users write for the ones the schema knows
SYNONYMS = {"variance": "std", "var": "std", "sigma": "std", "sd": "std", "stddev": "std", "stdev": "std",
            "min": "low", "max": "high", "lower": "low", "upper": "high", "average": "mean", "mu": "mean",
            "initial_guess": "guess", "init": "guess"}


def _clean_loc(loc: tuple[Any, ...], data: Any) -> PathKey:
    """Drop pydantic's union tags (``uniform``, ``float``...) that are not keys of the file."""
    out: list[str | int] = []
    node = data
    for part in loc:
        if isinstance(node, dict) and part in node:
            out.append(part)
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            out.append(part)
            node = node[part]
        elif isinstance(node, dict) and isinstance(part, str) and (
            part in SUPPORTED_DISTRIBUTIONS or "[" in part or part in ("float", "str", "int", "function-after")
            or part.endswith("Spec")
        ):
            continue
        else:
            out.append(part)
            node = None
    return tuple(out)


def _unknown_key(path: PathKey, loc: tuple[Any, ...], vocabulary: Any) -> tuple[str, str]:
    """The message and hint for a key the schema does not know at ``path``; inside a
    distribution, the words are that distribution's keys (``mean`` is a key of normal, not
    of laplace)."""
    key = str(path[-1]) if path else "?"
    tag = next((str(part) for part in reversed(loc[:-1]) if str(part) in DISTRIBUTIONS), None)  # the innermost
    keys = [k for k in DISTRIBUTIONS[tag].model_fields if k != "dist"] if tag else vocabulary
    guess = SYNONYMS.get(key.lower()) if not tag or SYNONYMS.get(key.lower()) in keys else None
    if tag and "loc" in keys and key.lower() in ("mean", "mu", "location", "average"):
        guess = "loc"
    guess = guess or ex.did_you_mean(key, keys)
    if guess == key or (tag and guess not in keys):
        guess = None
    if key.lower() in ("variance", "var") and (not tag or "std" in keys):
        return f"unknown key '{key}'", "did you mean 'std'? (the standard deviation: the square root of the variance)"
    if guess:
        return f"unknown key '{key}'", f"did you mean '{guess}'?"
    if tag:
        return f"unknown key '{key}' for a {tag} distribution", f"{tag} takes: {', '.join(keys)}"
    return f"unknown key '{key}'", "remove it; see the README for the keys"


def pydantic_errors(exc: ValidationError, doc: Document) -> list[InputError]:
    vocabulary = field_vocabulary()
    errors: list[InputError] = []
    seen: set[tuple[PathKey, str]] = set()
    for err in exc.errors():
        path = _clean_loc(tuple(err["loc"]), doc.data)
        kind = err["type"]
        msg = str(err["msg"]).removeprefix("Value error, ")
        hint = None
        if kind == "extra_forbidden":
            msg, hint = _unknown_key(path, tuple(err["loc"]), vocabulary)
        elif kind == "missing":
            msg = f"missing required key '{path[-1]}'" if path else "missing required key"
        elif kind == "union_tag_invalid":
            tag = str(err.get("ctx", {}).get("tag", "?"))
            if tag == "mixture" and "components" in path:
                errors.append(InputError("a mixture's components cannot be mixtures", doc.locate(path),
                                         "list the inner mixture's components in the outer one, each weight "
                                         "multiplied by the inner mixture's"))
                continue
            if tag.lower() in NO_MOMENTS:
                msg = f"distribution '{tag}' is not supported: {NO_MOMENTS[tag.lower()]}, so moment bounds do not exist"
            else:
                msg = f"unknown distribution '{tag}'"
            hint = "supported: " + ", ".join(SUPPORTED_DISTRIBUTIONS)
            alias = DISTRIBUTION_ALIASES.get(tag.lower()) or ex.did_you_mean(tag, list(SUPPORTED_DISTRIBUTIONS))
            if alias and alias != tag:
                hint = f"did you mean '{alias}'? " + hint
        elif kind == "union_tag_not_found":
            msg = "missing 'dist': name the distribution"
            hint = "supported: " + ", ".join(SUPPORTED_DISTRIBUTIONS)
        elif kind in ("greater_than", "less_than", "greater_than_equal", "less_than_equal"):
            got = err.get("input")
            msg = f"{msg} (got {got})"
        if (path, msg) in seen:
            continue
        seen.add((path, msg))
        errors.append(InputError(msg, doc.locate(path), hint))
    return errors


