"""Parsers of the CLI's option values: what typer cannot check by type alone."""

from __future__ import annotations

import typer

from riskplan.errors import InputError


def count(text: str) -> int:
    """A whole number of samples, also in scientific notation (1e6) or with underscores."""
    value = str(text).strip().replace("_", "")
    try:
        number = float(value)
    except ValueError:
        raise typer.BadParameter(f"'{text}' is not a number of samples") from None
    if not number.is_integer() or number < 1 or number > 1e15:
        raise typer.BadParameter(f"'{text}' is not a whole number of samples >= 1")
    return int(number)


def count_or_zero(text: str) -> int:
    """:func:`count`, or 0 (none at all)."""
    if str(text).strip() in ("0", "0.0", "0e0"):
        return 0
    return count(text)


def order(text: str | None) -> int | str | None:
    if text is None or text == "auto":
        return text
    if text.strip().isdigit():
        return int(text)
    raise InputError(f"--order must be 4, 6, 8 or auto (got '{text}')")


def pair(text: str, option: str) -> tuple[float, float]:
    from riskplan.spec.expressions import ExpressionError, parse_number

    parts = text.split(",")
    try:
        lo, hi = (parse_number(p) for p in parts)
    except (ValueError, ExpressionError):
        raise InputError(f"{option} takes two numbers 'low,high' (got '{text}')") from None
    if not lo < hi:
        raise InputError(f"{option} needs low < high (got '{text}')")
    return lo, hi
