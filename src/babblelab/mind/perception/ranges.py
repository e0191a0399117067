"""The ranges of the perception parameters a study may set.

A value outside its range is a ValueError that names the parameter as a study writes it
(``sift.octave_layers``, ``som.rows``, ``learning_rate``), raised when the parameters are made,
before any image is seen. Without the check some values fail deep inside OpenCV or NumPy (no
map units, no development views), one makes SIFT's pyramid exhaust the memory (no octave
layers), and others quietly learn nothing (a negative or NaN learning rate).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class Range:
    low: float
    high: float
    low_open: bool = False
    """The low end itself is not allowed (a rate or a radius of 0)."""

    def admits(self, value: float) -> bool:
        above = self.low < value if self.low_open else self.low <= value
        return above and value <= self.high  # NaN fails both comparisons

    def __str__(self) -> str:
        if self.low_open:
            return f"above {self.low:g} and at most {self.high:g}"
        return f"between {self.low:g} and {self.high:g}"


def check_ranges(params: object, prefix: str, ranges: Mapping[str, Range]) -> None:
    """Raise ValueError for the first of ``params``' fields outside its range."""
    for name, allowed in ranges.items():
        value = getattr(params, name)
        if not allowed.admits(value):
            raise ValueError(f"{prefix}{name} must be {allowed}, got {value!r}")
