"""What a report section is: a function that computes its block of stats.json from the study, a
template that shows the block, and, if it needs them, CSV tables and figures of its own.

A section whose study has nothing for it (``compute`` returns None) leaves no trace: no key in
stats.json, nothing on the page, and its tables are removed from a reused output folder.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from babblelab.tables.load import StudyData

if TYPE_CHECKING:
    from babblelab.analysis.adherence import ProgrammeSource


@dataclass(frozen=True)
class SectionInput:
    """What a section's numbers are computed from."""

    data: StudyData
    seed: int
    n_resamples: int
    warnings: list[str]  # append to it: the notes of the page and stats.json's "warnings" show them
    numbers: dict  # the core blocks (and earlier sections' blocks) already computed, read only
    programme: ProgrammeSource | None = None  # a programme's adherence table, when the source has one


@dataclass(frozen=True)
class Section:
    """One optional part of the report, stored under ``key`` in stats.json and shown by the template
    ``templates/sections/<key>.html.j2``, which gets ``block`` (this section's dict), ``result`` (the
    whole of stats.json) and ``figures`` (every figure's paths, by name)."""

    key: str
    compute: Callable[[SectionInput], dict | None]
    write_tables: Callable[[dict, Path], None] | None = None
    tables: tuple[str, ...] = ()  # the files write_tables writes in the tables folder
    draw: Callable[[dict, Path, bool], dict[str, list[Path]]] | None = None  # (block, folder, simulated)

    @property
    def template(self) -> str:
        return f"sections/{self.key}.html.j2"
