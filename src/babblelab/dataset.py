"""The export as a Psych-DS dataset: its layout, its names and its metadata.

Psych-DS (schema 1.5.0) asks for: ``dataset_description.json`` at the root (schema.org
``Dataset`` with name, description and variableMeasured, which must list exactly the CSV
columns); a ``data/`` folder whose CSV files are named by keyword-value pairs
(``study-pilot2023_description-trials_data.csv``: lowercase keys from its vocabulary,
values of letters and digits only); a README at the root; and nowhere a second
``dataset_description.json``. Pilot sessions therefore go to ``data/pilot/`` with a
``file_metadata.json``, the specification's way to override the description for one folder.

Layout::

    dataset_description.json  README.md
    data/        study-<slug>_description-{trials,sessions,questionnaires}_data.csv, events.jsonl
    data/pilot/  the same for pilot sessions, and file_metadata.json
    documentation/codebook.csv
    materials/   study.json (and object pictures) of a live study
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from babblelab.study.config import Study

SCHEMA_VERSION = "Psych-DS 1.5.0"
DATA_FOLDER = "data"
PILOT_FOLDER = "pilot"  # inside data/
TABLES = ("trials", "sessions", "questionnaires")
EVENTS_FILE = "events.jsonl"
CODEBOOK = Path("documentation") / "codebook.csv"


def keyword_value(text: str) -> str:
    """A Psych-DS keyword value: letters and digits only ("pilot-2023" -> "pilot2023")."""
    return re.sub(r"[^A-Za-z0-9]", "", text) or "unnamed"


def table_name(slug: str, kind: str) -> str:
    return f"study-{keyword_value(slug)}_description-{kind}_data.csv"


def find_table(folder: Path, kind: str) -> Path:
    """The ``kind`` table of an export: ``data/…_description-<kind>_data.csv``, or ``<kind>.csv`` of
    exports made before the Psych-DS layout. A path that does not exist when there is neither."""
    data = folder / DATA_FOLDER if (folder / DATA_FOLDER).is_dir() else folder
    found = sorted(data.glob(f"*_description-{kind}_data.csv"))
    if len(found) > 1:
        from babblelab.errors import UserError

        raise UserError(f"{data} holds several {kind} tables ({', '.join(p.name for p in found)}); "
                        "an export folder holds one study")
    return found[0] if found else folder / f"{kind}.csv"


def pilot_folder(folder: Path) -> Path:
    """Where an export keeps its pilot sessions (``data/pilot/``; ``pilot/`` in older exports)."""
    new = folder / DATA_FOLDER / PILOT_FOLDER
    return new if new.is_dir() or (folder / DATA_FOLDER).is_dir() else folder / PILOT_FOLDER


# Variables ---------------------------------------------------------------------------------

_UTC = "ISO 8601 date and time, UTC"
UNITS = {
    "iteration": "trial number", "p_word": "probability (0 to 1)", "reward": "reward (+1 or -1)",
    "mar": "mean reward (-1 to 1)", "reaction_time_ms": "ms", "iterations": "trials",
    "mean_reward": "mean reward (-1 to 1)", "terminal_accuracy": "proportion (0 to 1)",
    "human_accuracy": "proportion (0 to 1)", "convergence_time": "trials", "mar_auc": "mean reward (-1 to 1)",
    "prompted_at": _UTC, "given_at": _UTC, "started_at": _UTC, "ended_at": _UTC, "answered_at": _UTC,
    "study_version": "version number", "probe": "probe number", "retention_probes": "probes",
    "retention_accuracy": "proportion (0 to 1)",
}
_RATINGS = ("sam_", "likert_", "godspeed_")
_FLAGS = ("pilot", "simulated", "word_known", "converged", "censored", "correct")


def _levels(name: str, study: Study | None) -> list[str] | None:
    from babblelab.mind.feedback import FEEDBACK_KINDS
    from babblelab.study.config import NEGATIVE_EXPRESSION, POLICIES, POSITIVE_EXPRESSIONS

    fixed: dict[str, list[str]] = {"feedback": list(FEEDBACK_KINDS), "reward": ["1", "-1"], "perception": ["symbolic", "sift"],
             "policy": list(POLICIES), "expression": [NEGATIVE_EXPRESSION, *POSITIVE_EXPRESSIONS],
             "end_reason": ["converged", "needs_fulfilled", "max_iterations", "abandoned", "running"]}
    if name in _FLAGS:
        return ["true", "false"]
    if name in fixed:
        return fixed[name]
    if study is None:
        return None
    from_study = {"condition": [c.name for c in study.conditions], "need": list(study.needs),
                  "predicted_need": list(study.needs), "object": [o.id for o in study.objects]}
    return from_study.get(name)


def variable(name: str, description: str, study: Study | None = None) -> dict[str, Any]:
    """One schema.org PropertyValue of variableMeasured: unit, levels and the value that means missing."""
    entry: dict[str, Any] = {"@type": "PropertyValue", "name": name, "description": description}
    if name in UNITS:
        entry["unitText"] = UNITS[name]
    if name.startswith(_RATINGS) and not name.endswith(("_at", "comments")):
        entry.update(unitText="rating (1 to 5)", minValue=1, maxValue=5)
    levels = _levels(name, study)
    if levels:
        entry["levels"] = levels
    entry["naValues"] = [""]  # an empty cell: not asked, not answered, or not applicable
    return entry


def description_document(name: str, description: str, simulated: bool, variables: list[dict[str, Any]],
                         dataset: Any = None) -> dict[str, Any]:
    """The root dataset_description.json; recommended fields from the study's ``[dataset]`` table."""
    document: dict[str, Any] = {
        "@context": "https://schema.org/",
        "@type": "Dataset",
        "schemaVersion": SCHEMA_VERSION,
        "name": name,
        "description": (dataset.description if dataset is not None and dataset.description else description),
        "keywords": ["human-robot interaction", "differential outcomes training", "language acquisition"]
        + (["simulated"] if simulated else []),
    }
    if dataset is not None:
        if dataset.author:
            document["author"] = list(dataset.author)
        for key in ("citation", "license", "url"):
            if getattr(dataset, key):
                document[key] = getattr(dataset, key)
        if dataset.funder:
            document["funder"] = "; ".join(dataset.funder)
    document["variableMeasured"] = variables
    return document


def pilot_metadata(name: str) -> dict[str, Any]:
    """data/pilot/file_metadata.json: the folder's own name and description, the rest inherited."""
    return {"@context": "https://schema.org/", "@type": "Dataset", "name": f"{name}: PILOT sessions",
            "description": "Pilot sessions only (every row has pilot = true): tests of the study before it ran, "
                           "never to be analysed with the real data."}


def readme(name: str, description: str, slug: str, counts: dict[str, Any], simulated: bool,
           has_materials: bool, dataset: Any = None) -> str:
    tables = "\n".join(table_line(slug, kind, counts)
                       for kind in (*TABLES, *(kind for kind in OPTIONAL_TABLES if kind in counts)))
    lines = [f"# {name}", "", description, ""]
    if simulated:
        lines += ["**SIMULATED data**: model caregivers, not people, gave the objects (column `simulated`).", ""]
    lines += ["A Psych-DS dataset (" + SCHEMA_VERSION + ") written by BabbleLab. Every column of every table is "
              "described in `dataset_description.json` (variableMeasured: meaning, unit, levels; an empty cell "
              "is a missing value) and in `documentation/codebook.csv`.", "", "## Files", "", tables,
              f"- `data/{EVENTS_FILE}`: the event log each session's rows were built from, one JSON event a line.",
              "- `documentation/codebook.csv`: file, column, description."]
    if has_materials:
        lines.append("- `materials/study.json`: the study config; with a session's seed it replays every robot "
                     "decision.")
    if "pilot" in counts:
        lines.append(f"- `data/{PILOT_FOLDER}/`: {counts['pilot'].get('sessions', 0)} PILOT sessions, kept apart "
                     "from the real data (the same tables; `file_metadata.json` says so).")
    lines += ["", "## Keys", "", "Sessions: one row per `session`. Trials: one row per (`session`, `iteration`). "
              "Questionnaires: one row per `session` that answered. `participant` is a pseudonym; a participant may "
              "have several sessions.", "", "Analyse it with `babblelab analyze THIS_FOLDER --out report/`."]
    if dataset is not None and (dataset.citation or dataset.license):
        lines += ["", "## Citation and licence", ""]
        lines += [f"Cite as: {dataset.citation}"] if dataset.citation else []
        lines += [f"Licence: {dataset.license}"] if dataset.license else []
    return "\n".join(lines) + "\n"


def table_line(slug: str, kind: str, counts: dict[str, Any]) -> str:
    """The README's line for table ``kind``: its file, its rows, what a row is."""
    return f"- `data/{table_name(slug, kind)}`: {counts.get(kind, 0)} rows; {_ABOUT[kind]}"


OPTIONAL_TABLES = ("probes", "adherence")  # a programme's, listed when the export wrote them
_ABOUT = {"trials": "one row per trial (need, word, object, reward, feedback shown, times).",
          "sessions": "one row per session (condition, outcome measures, convergence; censored sessions kept).",
          "questionnaires": "one row per answered questionnaire (SAM, Likert, Godspeed, comments).",
          "probes": "one row per retention probe of a programme's later sessions (trials without feedback, "
                    "apart from the training trials; correct: the object satisfied the probed need).",
          "adherence": "one row per participant of a training programme: sessions planned, done (of which done "
                       "late), missed and pending on the day the table was written (a simulation's: the day after "
                       "its last window closed), and adherence, done / (done + missed)."}
