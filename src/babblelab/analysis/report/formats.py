"""How numbers are written on the page and in the CSV tables' text cells."""

from __future__ import annotations

import math

MISSING = "—"


def fmt(value: float | None, digits: int = 2, missing: str = MISSING) -> str:
    """A number with ``digits`` decimals; ``missing`` for None or NaN (a test that could not run).
    A value that rounds to zero is written 0.00, never −0.00: a reader takes the sign for a direction."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return missing
    return f"{value:z.{digits}f}"


def p_text(value: float | None) -> str:
    """A p-value as a paper writes it: three decimals, or "< 0.001"."""
    if value is None:
        return MISSING
    return "< 0.001" if value < 0.001 else f"{value:.3f}"


def general(value: float) -> str:
    """A level or criterion in its shortest form (0.9, not 0.900)."""
    return f"{value:g}"
