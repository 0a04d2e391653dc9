"""Printing a number next to the threshold it is judged against."""

from __future__ import annotations


def digits(value: float, needed: float, least: int = 4) -> str:
    """``value`` with at least ``least`` decimals, and where it exceeds ``needed`` as many
    more as it takes to show that (0.050008 against 0.05 is "0.05001", not "0.0500")."""
    for places in range(least, 16):
        text = f"{value:.{places}f}"
        if value <= needed or float(text) > needed:
            return text
    return repr(value)
