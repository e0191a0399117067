"""Reading a study into tidy tables: an export folder now, a database URL through a hook later.

The export schema is fixed in ``docs/contracts.md``. Files are read as text and converted column
by column, so a bad cell gets an error naming the file, the column and the row, never a traceback.

Database sources plug in with :func:`register_source_loader`: the store/server code registers a
``(matches, load)`` pair, e.g. ``matches = lambda s: "://" in s``; until one is registered a URL
gets a clear "not yet supported" :class:`UserError`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import pandas as pd

from babblelab.csvcells import read_cell
from babblelab.dataset import find_table, pilot_folder
from babblelab.errors import UserError
from babblelab.export import GODSPEED_COLUMNS, SESSION_COLUMNS, TRIAL_COLUMNS
from babblelab.session.session import RATING_HIGH, RATING_LOW, SAM_DIMENSIONS
from babblelab.study.config import LIKERT_ITEMS as LIKERT_ITEM_IDS

LIKERT_ITEMS = tuple(f"likert_{item}" for item in LIKERT_ITEM_IDS)  # their columns in questionnaires.csv
QUESTIONNAIRE_COLUMNS = (
    "study", "participant", "session", "condition", "feedback", "pilot", "simulated",
    *(f"sam_{d}" for d in SAM_DIMENSIONS), *LIKERT_ITEMS, *GODSPEED_COLUMNS, "comments", "answered_at",
)

# Columns the analysis reads; the other contract columns may be absent without harm.
_NEEDED = {
    "trials.csv": ("session", "condition", "feedback", "iteration", "reward", "mar"),
    "sessions.csv": ("study", "session", "condition", "feedback", "pilot", "simulated", "policy", "iterations",
                     "mean_reward", "terminal_accuracy", "human_accuracy", "converged", "convergence_time"),
    "questionnaires.csv": ("session", "condition", "feedback"),
}
_NUMBERS = {
    "trials.csv": ("iteration", "reward", "mar", "p_word", "reaction_time_ms"),
    "sessions.csv": ("iterations", "mean_reward", "terminal_accuracy", "human_accuracy", "convergence_time",
                     "mar_auc"),
    # Godspeed columns are absent from exports made before them: filled empty, like any optional column.
    "questionnaires.csv": (*(f"sam_{d}" for d in SAM_DIMENSIONS), *LIKERT_ITEMS, *GODSPEED_COLUMNS),
}
_REQUIRED_VALUES = {  # columns where an empty cell is a broken export, not a missing answer
    "trials.csv": ("session", "condition", "iteration", "reward"),
    "sessions.csv": ("study", "session", "condition", "iterations"),
    "questionnaires.csv": ("session",),
}
_FLAGS = ("pilot", "simulated", "converged", "censored", "word_known", "word_paid_off")
_TRUE, _FALSE = {"true", "1", "yes"}, {"false", "0", "no"}


@dataclass(frozen=True)
class StudyData:
    """One study's tables. ``questionnaires`` is empty (with the contract columns) when absent."""

    sessions: pd.DataFrame
    trials: pd.DataFrame
    questionnaires: pd.DataFrame
    source: str
    study: str
    notes: tuple[str, ...] = ()
    window: int = 5          # m of MAR, from the study's [end] (study.json) when the source has it
    criterion: float = 0.9   # c of convergence, likewise

    @property
    def simulated(self) -> bool:
        return bool(len(self.sessions)) and bool(self.sessions["simulated"].all())


SourceLoader = Callable[[str, "str | None"], StudyData]
_SOURCE_LOADERS: list[tuple[Callable[[str], bool], SourceLoader]] = []


def register_source_loader(matches: Callable[[str], bool], load: SourceLoader) -> None:
    """Let another part of BabbleLab (e.g. the store) answer sources such as database URLs."""
    _SOURCE_LOADERS.insert(0, (matches, load))


def looks_like_url(source: str) -> bool:
    return "://" in source


def load_source(source: str, study: str | None = None) -> StudyData:
    """Load a study from an export folder or (once a loader is registered) a database URL."""
    for matches, load in _SOURCE_LOADERS:
        if matches(source):
            return load(source, study)
    if looks_like_url(source):
        raise UserError(
            f"database sources are not yet supported by 'babblelab analyze' ({source.split('://')[0]}://…); "
            "export the study with 'babblelab export' and analyse the folder"
        )
    return load_folder(Path(source), study)


def load_folder(folder: Path, study: str | None = None) -> StudyData:
    """Read the trials, sessions and (optional) questionnaires tables of an export folder (the
    Psych-DS layout's ``data/``, or the flat files of older exports), plus its pilot folder when
    there is one (those sessions are marked pilot)."""
    if not folder.is_dir():
        raise UserError(f"export folder not found: {folder}")
    sessions, trials, questionnaires, answered = _read_tables(folder)
    notes = []
    pilot = pilot_folder(folder)
    if find_table(pilot, "sessions").is_file():
        pilot_tables = _read_tables(pilot)
        for table in pilot_tables[:3]:
            table["pilot"] = True
        sessions, trials, questionnaires = (
            pd.concat([main, pilot], ignore_index=True) for main, pilot in zip((sessions, trials, questionnaires),
                                                                             pilot_tables[:3])
        )
        answered = answered or pilot_tables[3]
    if not answered:
        notes.append("no questionnaires.csv in the export: Fig. 4 and Table 1 are empty")
    chosen = _choose_study(sessions, study, folder)
    config = next((p for p in (folder / "materials" / "study.json", folder / "study.json") if p.is_file()),
                  folder / "materials" / "study.json")
    window, criterion, end_note = study_end(config)
    notes += end_note
    data = StudyData(
        sessions=sessions[sessions["study"] == chosen].reset_index(drop=True),
        trials=_of_study(trials, chosen),
        questionnaires=_of_study(questionnaires, chosen),
        source=str(folder),
        study=chosen,
        notes=tuple(notes),
        window=window,
        criterion=criterion,
    )
    return _check_links(data)


def end_rule_of(config: dict) -> tuple[int, float]:
    """(MAR window m, convergence criterion c) of a study config as dumped to JSON."""
    from pydantic import ValidationError

    from babblelab.study.config import EndRule

    end = config.get("end") or {}
    # The study file's own rule for m and c: an export's study.json can be edited, and a window of
    # -3 or a criterion of 7 were analysed silently.
    given = {key: end[key] for key in ("window", "criterion") if key in end}
    try:
        rule = EndRule.model_validate(given)
    except ValidationError as error:
        first = error.errors()[0]
        raise ValueError(f"end.{first['loc'][0]}: {first['msg']} (got {first['input']!r})") from None
    return rule.window, rule.criterion


def study_end(path: Path) -> tuple[int, float, list[str]]:
    """m and c from an export's study.json; the defaults 5 and 0.9, with a note, without one."""
    import json

    if not path.is_file():
        return 5, 0.9, ["no materials/study.json in the export: MAR window m = 5 and criterion 0.9 assumed"]
    try:
        window, criterion = end_rule_of(json.loads(path.read_text(encoding="utf-8")))
    except (ValueError, TypeError, AttributeError, UnicodeDecodeError) as error:
        raise UserError(f"{path} is not a readable study config: {error}") from None
    return window, criterion, []


def _read_tables(folder: Path) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, bool]:
    """(sessions, trials, questionnaires, whether questionnaires.csv exists) of one folder."""
    sessions = _read_table(folder, "sessions.csv", SESSION_COLUMNS)
    trials = _read_table(folder, "trials.csv", TRIAL_COLUMNS)
    answered = find_table(folder, "questionnaires").is_file()
    if answered:
        questionnaires = _read_table(folder, "questionnaires.csv", QUESTIONNAIRE_COLUMNS)
    else:
        questionnaires = _typed(pd.DataFrame(columns=list(QUESTIONNAIRE_COLUMNS), dtype=str), "questionnaires.csv")
    return sessions, trials, questionnaires, answered


def _of_study(table: pd.DataFrame, study: str) -> pd.DataFrame:
    if "study" not in table.columns:
        return table.reset_index(drop=True)
    return table[(table["study"] == study) | (table["study"] == "")].reset_index(drop=True)


def _choose_study(sessions: pd.DataFrame, study: str | None, folder: Path) -> str:
    present = sorted(set(sessions["study"]))
    if not present:
        raise UserError(f"{folder / 'sessions.csv'} has no sessions")
    return choose_study(present, study, "the export", "this export")


def choose_study(present: list[str], study: str | None, holder: str, place: str) -> str:
    """``study`` if ``present`` has it, or the only study present; else a clear error."""
    if study is None:
        if len(present) > 1:
            raise UserError(f"{holder} holds several studies ({', '.join(present)}); choose one with --study")
        return present[0]
    if study not in present:
        raise UserError(f"study {study!r} is not in {place} (it holds: {', '.join(present)})")
    return study


def _read_table(folder: Path, name: str, contract: tuple[str, ...]) -> pd.DataFrame:
    """The table ``name`` ("sessions.csv" stands for the sessions table, in either layout)."""
    path = find_table(folder, name.removesuffix(".csv"))
    if not path.is_file():
        raise UserError(f"{name} is missing from the export folder {folder} "
                        f"(looked for data/study-*_description-{name.removesuffix('.csv')}_data.csv and {name})")
    try:
        table = pd.read_csv(path, dtype=str, keep_default_na=False, na_values=[])
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as error:
        raise UserError(f"{path} is not a readable CSV file: {str(error).splitlines()[0]}") from None
    missing = [column for column in _NEEDED[name] if column not in table.columns]
    if missing:
        raise UserError(f"{path} lacks the column(s) {', '.join(missing)} (see docs/contracts.md)")
    for column in _REQUIRED_VALUES[name]:
        empty = table[column].str.strip() == ""
        if empty.any():
            raise UserError(f"{name}, column {column}, row {int(empty.idxmax()) + 2}: empty, but every row needs a value")
    for column in contract:  # optional contract columns: present, empty
        if column not in table.columns:
            table[column] = ""
    typed = _typed(table, name)
    if name == "questionnaires.csv":
        _check_ratings(typed)
    return typed


def _check_ratings(table: pd.DataFrame) -> None:
    """Every answer (and Godspeed mean) on the answer scale: a 999 would otherwise move a mean silently."""
    for column in _NUMBERS["questionnaires.csv"]:
        values = table[column]
        outside = values.notna() & ~values.between(RATING_LOW, RATING_HIGH)
        if outside.any():
            row = int(outside.idxmax())
            raise UserError(f"questionnaires.csv, column {column}, row {row + 2}: {values[row]:g} is outside the "
                            f"answer scale {RATING_LOW} to {RATING_HIGH}")


def _typed(table: pd.DataFrame, name: str) -> pd.DataFrame:
    table = table.copy()
    for column in table.columns:
        if column in _NUMBERS[name]:
            table[column] = _numbers(table[column], name, column)
        elif column in _FLAGS:
            table[column] = _flags(table[column], name, column)
        else:
            table[column] = _text(table[column])
    return table


def _text(column: pd.Series) -> pd.Series:
    """Text cells without the spreadsheet-safety mark; the design's labels also without padding
    (and feedback in lower case)."""
    cells = _Distinct(column)
    text = cells.values.map(read_cell)
    if column.name in ("feedback", "condition", "policy"):
        text = text.str.strip()
    return cells.spread(text.str.lower() if column.name == "feedback" else text)


class _Distinct:
    """A column as its distinct cells (``values``, in order of appearance) and each row's code.

    Each conversion depends on a cell's text alone, and an export's columns repeat a few values
    over many rows: converting each distinct cell once gives every row the same value."""

    def __init__(self, column: pd.Series):
        codes, distinct = pd.factorize(column.to_numpy(dtype=object), use_na_sentinel=False)
        self.column, self.codes, self.values = column, codes, pd.Series(distinct, dtype=object)

    def spread(self, converted: pd.Series) -> pd.Series:
        """Each row's converted cell, from one per distinct cell."""
        return pd.Series(converted.to_numpy()[self.codes], index=self.column.index, name=self.column.name)

    def first_row(self, wrong: pd.Series) -> tuple[int, int]:
        """(row label, distinct index) of the first row whose cell is ``wrong``."""
        position = int(wrong.to_numpy()[self.codes].argmax())
        return int(self.column.index[position]), int(self.codes[position])


def _numbers(column: pd.Series, name: str, label: str) -> pd.Series:
    cells = _Distinct(column)
    text = cells.values.str.strip()
    numbers = text.where(text != "")
    bad = pd.to_numeric(numbers, errors="coerce").isna() & (text != "")
    if bad.any():
        row, which = cells.first_row(bad)
        raise UserError(f"{name}, column {label}, row {row + 2}: {text[which]!r} is not a number")
    # Parsed by float(), not pd.to_numeric: its fast parser can be one ulp off (2.3333333333333335
    # → 2.333333333333333), so exported values would not read back exactly and bootstrap ties shift.
    return cells.spread(numbers.astype(float))


def _flags(column: pd.Series, name: str, label: str) -> pd.Series:
    cells = _Distinct(column)
    text = cells.values.str.strip().str.lower()
    bad = ~text.isin(_TRUE | _FALSE | {""})
    if bad.any():
        row, which = cells.first_row(bad)
        raise UserError(f"{name}, column {label}, row {row + 2}: {cells.values[which]!r} is not true or false")
    return cells.spread(text.isin(_TRUE))


def _version_order(text: str) -> tuple[int, str]:
    return (int(text), "") if text.isdigit() else (10**9, text)


def _check_links(data: StudyData) -> StudyData:
    repeated = data.sessions["session"][data.sessions["session"].duplicated()]
    if not repeated.empty:
        raise UserError(f"session {repeated.iloc[0]!r} appears more than once in sessions.csv")
    known = set(data.sessions["session"])
    orphans = sorted(set(data.trials["session"]) - known)
    notes = list(data.notes)
    if orphans:
        notes.append(f"{len(orphans)} session(s) in trials.csv are not in sessions.csv and are ignored")
    versions = sorted({v for v in data.sessions["study_version"].astype(str).str.strip() if v}, key=_version_order)
    if len(versions) > 1:
        notes.append(f"MIXED STUDY VERSIONS: sessions ran versions {', '.join(versions)} of the study config "
                     "(column study_version); the study changed between them, so compare them with care")
    trials = data.trials[data.trials["session"].isin(known)].reset_index(drop=True)
    questionnaires = data.questionnaires[data.questionnaires["session"].isin(known)].reset_index(drop=True)
    return replace(data, trials=trials, questionnaires=questionnaires, notes=tuple(notes))


def select_sessions(data: StudyData, include_pilot: bool = False, include_simulated: bool | None = None) -> StudyData:
    """Apply the pilot and simulated-data rules (see docs/analysis.md) to every table.

    ``include_simulated``: None = analyse whatever the export holds, but refuse a mix of
    simulated and real sessions; True = allow the mix; False = drop simulated sessions.
    """
    sessions, notes = data.sessions, list(data.notes)
    if not include_pilot and sessions["pilot"].any():
        notes.append(f"{int(sessions['pilot'].sum())} pilot session(s) excluded (use --include-pilot to keep them)")
        sessions = sessions[~sessions["pilot"]]
    simulated = sessions["simulated"]
    if include_simulated is False and simulated.any():
        notes.append(f"{int(simulated.sum())} simulated session(s) excluded")
        sessions = sessions[~simulated]
    elif include_simulated is None and simulated.any() and not simulated.all():
        raise UserError(
            f"the data mix {int(simulated.sum())} simulated and {int((~simulated).sum())} real sessions; "
            "analyse them apart (--exclude-simulated) or together on purpose (--allow-mixed)"
        )
    if sessions.empty:
        raise UserError("no sessions are left to analyse after excluding pilot/simulated sessions")
    keep = set(sessions["session"])
    return replace(
        data,
        sessions=sessions.reset_index(drop=True),
        trials=data.trials[data.trials["session"].isin(keep)].reset_index(drop=True),
        questionnaires=data.questionnaires[data.questionnaires["session"].isin(keep)].reset_index(drop=True),
        notes=tuple(notes),
    )
