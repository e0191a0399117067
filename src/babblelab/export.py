"""The tidy export shared by live studies and simulations (docs/contracts.md).

Rows are built from event logs, whichever path wrote them, so a simulated study and a
live one have one schema; simulated rows carry ``simulated = true``. Exports are
pseudonymous: they hold participant and session pseudonyms, never tokens.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from itertools import chain
from pathlib import Path
from typing import Any

from babblelab import dataset
from babblelab.csvcells import FORMULA_STARTS, MARK, SafeWriter, safe_cell
from babblelab.session.events import Event
from babblelab.session.metrics import summarize, word_paid_off
from babblelab.study.godspeed import GODSPEED_ITEMS, GODSPEED_SERIES, series_items, series_means

TRIAL_COLUMNS = ("study", "study_version", "participant", "session", "condition", "feedback", "pilot", "simulated", "perception",
                 "caregiver", "policy", "seed", "iteration", "need", "word", "p_word", "word_known", "word_paid_off",
                 "object", "reward", "mar", "expression", "sound", "predicted_need", "prompted_at", "given_at",
                 "reaction_time_ms")
SESSION_COLUMNS = ("study", "study_version", "participant", "session", "condition", "feedback", "pilot", "simulated", "perception",
                   "caregiver", "policy", "seed", "vocabulary", "iterations", "end_reason", "mean_reward",
                   "terminal_accuracy", "human_accuracy", "converged", "convergence_time", "censored", "mar_auc",
                   "started_at", "ended_at", "completion_code", "programme_session", "retention_probes",
                   "retention_accuracy")
# Retention probes of a programme's later sessions, apart from the training trials (written when there are any).
PROBE_COLUMNS = ("study", "study_version", "participant", "session", "condition", "feedback", "pilot", "simulated",
                 "programme_session", "probe", "need", "word", "object", "correct", "prompted_at", "given_at",
                 "reaction_time_ms")
# Only on request (--include-external-ids): a panel's id can lead back to the person.
EXTERNAL_ID_COLUMNS = ("external_id", "recruitment_params")
# Per series: its items, then its mean (godspeed_<series>); empty where Godspeed was not asked.
GODSPEED_COLUMNS = tuple(column for series in GODSPEED_SERIES
                         for column in (*(f"godspeed_{i}" for i in series_items(series.id)), f"godspeed_{series.id}"))
QUESTIONNAIRE_COLUMNS = ("study", "participant", "session", "condition", "feedback", "pilot", "simulated",
                         "sam_valence", "sam_arousal", "sam_dominance", "likert_reaction_wanted",
                         "likert_visual_wanted", "likert_audible_wanted", "likert_response_unwanted",
                         "likert_appearance", *GODSPEED_COLUMNS, "comments", "answered_at")

DESCRIPTIONS = {
    "study": "Study slug.",
    "study_version": "Version of the study config the session ran (babblelab study update makes the next); "
                     "empty for simulations.",
    "participant": "Pseudonymous participant id.",
    "session": "Pseudonymous session id.",
    "condition": "Condition name in the study config.",
    "feedback": "dot (need-specific positive expression), nondot (random positive expression) or common "
                "(one positive expression for every need).",
    "pilot": "true for pilot sessions, kept apart from real data.",
    "simulated": "true when a model caregiver, not a person, gave the objects.",
    "perception": "symbolic (told the object's identity) or sift (learned from images).",
    "caregiver": "Model caregiver for simulated rows; empty for people.",
    "policy": "The robot's word-choice policy.",
    "seed": "Session seed; with the config it determines every robot decision.",
    "iteration": "Trial number, from 1.",
    "need": "The need the robot expressed (argmax motivation; in a retention probe, the need probed).",
    "word": "The babbled word (in a retention probe, the robot's best word for the need).",
    "p_word": "Probability the policy gave the babbled word (for off-policy evaluation).",
    "word_known": "true when this word had already earned this need earlier in the session (the robot's table).",
    "word_paid_off": "true when this word had been followed by a positive outcome earlier in the session "
                     "(what the caregiver could know; human_accuracy counts these trials).",
    "object": "Object the caregiver gave.",
    "reward": "+1 if the object satisfied the expressed need, else -1.",
    "mar": "Moving average of rewards, window m (paper §3.3).",
    "expression": "Feedback expression shown (sad, happy_arms, head_nod, antenna_wag).",
    "sound": "Feedback sound played.",
    "predicted_need": "Need perception predicted the object satisfies (empty: not informed).",
    "prompted_at": "UTC time the word was babbled (empty for simulations).",
    "given_at": "UTC time the object was given (empty for simulations).",
    "reaction_time_ms": "Client-measured time from the word to the give, in ms.",
    "vocabulary": "The robot's vocabulary, space-separated.",
    "iterations": "Trials completed.",
    "end_reason": "converged, needs_fulfilled, max_iterations, abandoned; running if not ended.",
    "mean_reward": "Mean of the session's rewards.",
    "terminal_accuracy": "Share of the last m trials that were rewarded.",
    "human_accuracy": "Share rewarded among trials whose word had been followed by a positive outcome before.",
    "converged": "true when MAR reached the criterion at some n >= m.",
    "convergence_time": "First n >= m with MAR_n >= criterion; empty when censored.",
    "censored": "true when the session never converged (kept in every analysis).",
    "mar_auc": "Area under the MAR curve divided by the number of trials.",
    "started_at": "UTC start time.",
    "ended_at": "UTC end time.",
    "completion_code": "Code shown to the participant at the end (to check a panel submission); empty for "
                       "simulations and unfinished sessions.",
    "external_id": "IDENTIFYING-ADJACENT: the recruitment panel's participant id (e.g. Prolific PID, SONA id). "
                   "Present only when exported with --include-external-ids; keep it apart from the data.",
    "recruitment_params": "IDENTIFYING-ADJACENT: the other panel URL parameters kept (recruitment.keep_params), "
                          "as JSON. Present only with --include-external-ids.",
    "sam_valence": "Self-Assessment Manikin valence, 1 (unhappy) to 5 (happy).",
    "sam_arousal": "SAM arousal, 1 (not stressed) to 5 (stressed).",
    "sam_dominance": "SAM dominance, 1 (not in control) to 5 (in control).",
    "likert_reaction_wanted": "Table 1: the robot's reactions when given an object it wanted (1-5).",
    "likert_visual_wanted": "Table 1: the robot's visual response when given an object it wanted (1-5).",
    "likert_audible_wanted": "Table 1: the robot's audible response when given an object it wanted (1-5).",
    "likert_response_unwanted": "Table 1: the robot's response when given an object it didn't want (1-5).",
    "likert_appearance": "Table 1: impression of the robot's appearance (1-5).",
    **{f"godspeed_{item.id}": f"Godspeed {series.name.lower()}: {item.left} (1) to {item.right} (5)."
       for series in GODSPEED_SERIES for item in GODSPEED_ITEMS if item.series == series.id},
    **{f"godspeed_{series.id}": f"Godspeed {series.name.lower()}: mean of its {len(series.anchors)} items (1-5); "
                                "empty unless all were answered."
       for series in GODSPEED_SERIES},
    "comments": "Free-text comments.",
    "answered_at": "UTC time the questionnaire was answered.",
    "programme_session": "Which session of the participant's training programme this was (from 1; a missed one "
                         "leaves its number out); empty outside a programme.",
    "retention_probes": "Retention probes answered at the start of this session (trials without feedback from "
                        "which the robot does not learn); 0 outside a programme's later sessions.",
    "retention_accuracy": "Share of this session's retention probes answered with the object that satisfies the "
                          "probed need; empty without probes.",
    "probe": "Retention probe number within its session, from 1.",
    "correct": "true when the object given satisfies the probed need (the participant was never told).",
    "planned": "Programme adherence: sessions the participant's programme plans.",
    "done": "Programme adherence: sessions done (within their window).",
    "done_late": "Programme adherence: of the sessions done, those done after their due day.",
    "missed": "Programme adherence: sessions whose window closed before they were done.",
    "pending": "Programme adherence: sessions not yet due, due today, or late with the window still open.",
    "adherence": "Programme adherence: done / (done + missed); empty before any session was done or missed.",
    "current_session": "The programme session the participant is on (from 1); empty when the programme is over.",
    "current_status": "That session's status on the export day: not_yet, due or late.",
    "next_due": "The day that session is due (programme time zone); empty when the programme is over.",
}
NOT_ENDED = "running"  # the end_reason of a session without a session_ended event
# The event log's lines: these fields in this order, JSON with these separators.
EVENT_LINE_FIELDS = ("study", "session", "participant", "seq", "type", "at", "data")
JSON_SEPARATORS = (", ", ": ")
SPREADSHEET_SAFETY = (f"A text cell that starts with {', '.join(repr(c) for c in FORMULA_STARTS)} is written with "
                      f"a leading {MARK} so that a spreadsheet shows it as text instead of running it as a formula; "
                      f"read_cell (babblelab.csvcells) or dropping that one {MARK} gives the raw text, which "
                      "events.jsonl keeps. Numbers are never marked.")


@dataclass
class SessionRecord:
    """One session's log with the pseudonymous labels an export needs."""

    study: str
    session: str
    participant: str
    events: list[Event]
    pilot: bool = False
    simulated: bool = False
    caregiver: str = ""
    times: list[str | None] = field(default_factory=list)  # per event, by seq
    window: int = 5
    criterion: float = 0.9
    completion_code: str | None = None
    external_id: str | None = None  # written only when an export asks for external ids
    recruitment_params: dict | None = None
    study_version: int | None = None  # the stored study version a live session ran; None when simulated
    programme_session: int | None = None  # which session of a training programme; None outside one

    def at(self, seq: int) -> str | None:
        return self.times[seq] if seq < len(self.times) else None

    def started(self) -> dict:
        return self.events[0].data


def _base(record: SessionRecord) -> dict:
    start = record.started()
    return {"study": record.study, "study_version": record.study_version, "participant": record.participant,
            "session": record.session,
            "condition": start["condition"], "feedback": start["feedback"], "pilot": record.pilot,
            "simulated": record.simulated}


def trial_rows(record: SessionRecord) -> list[dict]:
    start = record.started()
    base = {**_base(record), "perception": start["perception"], "caregiver": record.caregiver,
            "policy": start["policy"], "seed": start["seed"]}
    rows, current = [], {}
    for event in record.events:
        data = event.data
        if event.type == "need_expressed":
            current = {"iteration": data["iteration"], "need": data["need"]}
        elif event.type == "babbled":
            current.update(word=data["word"], p_word=data["p_word"], word_known=data["word_known"],
                           prompted_at=record.at(event.seq))
        elif event.type == "object_given":
            current.update(object=data["object"], given_at=record.at(event.seq),
                           reaction_time_ms=data.get("reaction_time_ms"))
        elif event.type == "outcome":
            current.update(reward=data["reward"], mar=data["mar"], expression=data["expression"],
                           sound=data["sound"], predicted_need=data["predicted_need"])
            rows.append({**base, **current})
    paid = word_paid_off([r["word"] for r in rows], [r["reward"] for r in rows])
    for row, paid_off in zip(rows, paid):
        row["word_paid_off"] = bool(paid_off)
    return rows


def probe_rows(record: SessionRecord) -> list[dict]:
    """One row per answered retention probe (a probe still waiting has no row)."""
    base = {**_base(record), "programme_session": record.programme_session}
    prompted: dict[int, dict] = {}
    rows = []
    for event in record.events:
        if event.type == "probe_prompted":
            prompted[event.data["probe"]] = {"need": event.data["need"], "word": event.data["word"],
                                             "prompted_at": record.at(event.seq)}
        elif event.type == "probe_answered":
            data = event.data
            rows.append({**base, "probe": data["probe"], **prompted[data["probe"]], "object": data["object"],
                         "correct": data["correct"], "given_at": record.at(event.seq),
                         "reaction_time_ms": data.get("reaction_time_ms")})
    return rows


def _retention(probes: list[dict]) -> dict:
    correct = [p["correct"] for p in probes]
    return {"retention_probes": len(correct), "retention_accuracy": sum(correct) / len(correct) if correct else None}


def session_row(record: SessionRecord, trials: list[dict] | None = None, probes: list[dict] | None = None) -> dict:
    trials = trial_rows(record) if trials is None else trials
    probes = probe_rows(record) if probes is None else probes
    start = record.started()
    summary = summarize([t["reward"] for t in trials], [t["word"] for t in trials],
                        record.window, record.criterion, [t["word_paid_off"] for t in trials])
    ended = next((e for e in record.events if e.type == "session_ended"), None)
    return {
        **_base(record), "perception": start["perception"], "caregiver": record.caregiver,
        "policy": start["policy"], "seed": start["seed"], "vocabulary": " ".join(start["vocabulary"]),
        "iterations": summary.iterations, "end_reason": ended.data["reason"] if ended else NOT_ENDED,
        "mean_reward": summary.mean_reward, "terminal_accuracy": summary.terminal_accuracy,
        "human_accuracy": summary.human_accuracy, "converged": summary.converged,
        "convergence_time": summary.convergence_time, "censored": summary.censored,
        "mar_auc": summary.mar_auc, "started_at": record.at(0),
        "ended_at": record.at(ended.seq) if ended else None, "completion_code": record.completion_code,
        "programme_session": record.programme_session, **_retention(probes),
        "external_id": record.external_id,
        "recruitment_params": json.dumps(record.recruitment_params, sort_keys=True) if record.recruitment_params else None,
    }


def questionnaire_row(record: SessionRecord) -> dict | None:
    answered = next((e for e in record.events if e.type == "questionnaire_answered"), None)
    if answered is None:
        return None
    sam, likert = answered.data.get("sam", {}), answered.data.get("likert", {})
    row = {**_base(record), "comments": answered.data.get("comments", ""), "answered_at": record.at(answered.seq)}
    row.update({f"sam_{k}": sam.get(k) for k in ("valence", "arousal", "dominance")})
    row.update({f"likert_{k}": likert.get(k) for k in ("reaction_wanted", "visual_wanted", "audible_wanted",
                                                        "response_unwanted", "appearance")})
    row.update(_godspeed_cells(answered.data.get("godspeed", {})))
    return row


def _godspeed_cells(answers: dict) -> dict:
    """Item scores and series means; every cell empty (None) for a study without Godspeed."""
    cells = {f"godspeed_{item.id}": answers.get(item.id) for item in GODSPEED_ITEMS}
    cells.update({f"godspeed_{series}": mean for series, mean in series_means(answers).items()})
    return cells


def cell_text(value) -> str:
    """The text of one table cell: "" for missing or NaN, true/false, repr of floats, safe text."""
    format_ = _CELL_FORMATS.get(type(value))  # the common types by one look-up: an export writes millions of cells
    return format_(value) if format_ is not None else _cell_of_a_subclass(value)


def _cell_of_a_subclass(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if value != value else repr(value)
    if isinstance(value, str):
        return safe_cell(value)
    return str(value)


_CELL_FORMATS: dict[type, Callable[[Any], str]] = {
    type(None): lambda value: "",
    bool: lambda value: "true" if value else "false",
    float: lambda value: "" if value != value else repr(value),
    str: safe_cell,
    int: str,
}


def csv_field(cell: str) -> str:
    """What the tables' CSV writer makes of one cell among several (quoted only when it must be)."""
    buffer = io.StringIO()
    csv.writer(buffer).writerow([cell, ""])  # a lone empty cell would be written as ""
    return buffer.getvalue()[: -len(",\r\n")]


def csv_fields(cells: list[str]) -> list[str]:
    """``csv_field`` of each cell; the CSV writer sees them all at once and, when it quotes none
    (the usual case), each field is its cell."""
    buffer = io.StringIO()
    csv.writer(buffer).writerow(cells)
    if len(cells) > 1 and buffer.getvalue() == CSV_DELIMITER.join(cells) + CSV_LINE_END:
        return cells
    return list(map(csv_field, cells))


CSV_DELIMITER, CSV_LINE_END = ",", "\r\n"  # csv.writer's defaults, which every table is written with


class Table:
    """A CSV table being written: its header on opening, then rows (dicts) or text already in CSV."""

    def __init__(self, path: Path, columns):
        self.file = path.open("w", newline="", encoding="utf-8")
        self.columns = columns
        self.writer = csv.writer(self.file)
        self.writer.writerow(columns)

    def write(self, row: dict) -> None:
        self.writer.writerow([cell_text(row.get(c)) for c in self.columns])

    def close(self) -> None:
        self.file.close()


def open_events(folder: Path):
    return (folder / dataset.EVENTS_FILE).open("w", encoding="utf-8")


def event_line(record: SessionRecord, event: Event) -> str:
    values = (record.study, record.session, record.participant, event.seq, event.type, record.at(event.seq), event.data)
    return json.dumps(dict(zip(EVENT_LINE_FIELDS, values)), separators=JSON_SEPARATORS) + "\n"


def write_export(out_dir: str | Path, records: Iterable[SessionRecord], name: str = "BabbleLab export",
                 description: str = "", include_events: bool = True, *, study: Any = None, slug: str | None = None,
                 pilot_records: Iterable[SessionRecord] | None = None, materials: dict[str, Any] | None = None,
                 include_external_ids: bool = False,
                 extra_tables: dict[str, tuple[tuple[str, ...], list[dict]]] | None = None) -> dict:
    """Write the export as a Psych-DS dataset (layout in ``babblelab.dataset``); returns counts of what was written.

    ``study`` gives the file names' study keyword, the levels of study-specific columns and the
    ``[dataset]`` metadata; ``pilot_records`` go to ``data/pilot/``; ``materials`` maps file names
    under ``materials/`` to JSON documents or bytes. Panel ids (EXTERNAL_ID_COLUMNS) go into the
    sessions table only with ``include_external_ids``. ``extra_tables`` maps a table kind (e.g. "adherence")
    to its columns and rows, written beside the others and described in the codebook.
    """
    columns = _columns(include_external_ids)
    out = Path(out_dir)
    records = iter(records)
    first = next(records, None)
    slug = slug or (study.slug if study is not None else first.study if first is not None else "export")
    counts, simulated = _write_tables(out / dataset.DATA_FOLDER, chain([first] if first else [], records), slug,
                                      include_events, columns)
    probed = counts.get("probes", 0) > 0
    if pilot_records is not None:
        pilot = out / dataset.DATA_FOLDER / dataset.PILOT_FOLDER
        counts["pilot"], _ = _write_tables(pilot, pilot_records, slug, include_events, columns)
        _write_json(pilot / "file_metadata.json", dataset.pilot_metadata(name))
        probed = probed or counts["pilot"].get("probes", 0) > 0
    if probed:
        columns = {**columns, "probes": PROBE_COLUMNS}
    for kind, (names, rows) in (extra_tables or {}).items():
        table = Table(out / dataset.DATA_FOLDER / dataset.table_name(slug, kind), names)
        for row in rows:
            table.write(row)
        table.close()
        counts[kind] = len(rows)
        columns = {**columns, kind: names}
    write_dataset_files(out, slug, columns, counts, simulated, name=name, description=description, study=study,
                        materials=materials)
    return counts


def write_dataset_files(out: Path, slug: str, columns: dict[str, tuple[str, ...]], counts: dict, simulated: bool, *,
                        name: str, description: str = "", study: Any = None,
                        materials: dict[str, Any] | None = None) -> None:
    """Everything of the dataset beside its tables (written already): materials, codebook, description, README."""
    for filename, content in (materials or {}).items():
        target = out / "materials" / filename
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(content) if isinstance(content, bytes) else _write_json(target, content, sort_keys=True)
    _write_codebook(out, slug, columns)
    text = description or ("Simulated data (model caregivers), BabbleLab." if simulated else "BabbleLab study data.")
    spec = study.dataset if study is not None else None
    variables = [dataset.variable(c, DESCRIPTIONS[c], study) for c in dict.fromkeys(chain(*columns.values()))]
    document = dataset.description_document(name, text, simulated, variables, spec)
    if "adherence" in counts:  # a programme's table beside the usual ones, named where a reader looks first
        document["description"] += " Also: " + dataset.table_line(slug, "adherence", counts).removeprefix("- ")
    _write_json(out / "dataset_description.json", document)
    (out / "README.md").write_text(dataset.readme(name, text, slug, counts, simulated, bool(materials), spec),
                                   encoding="utf-8")


ALL_COLUMNS = TRIAL_COLUMNS + SESSION_COLUMNS + QUESTIONNAIRE_COLUMNS + PROBE_COLUMNS
TABLE_COLUMNS = {"trials": TRIAL_COLUMNS, "sessions": SESSION_COLUMNS, "questionnaires": QUESTIONNAIRE_COLUMNS}


def _columns(include_external_ids: bool) -> dict[str, tuple[str, ...]]:
    if not include_external_ids:
        return TABLE_COLUMNS
    return {**TABLE_COLUMNS, "sessions": SESSION_COLUMNS + EXTERNAL_ID_COLUMNS}


def _write_tables(folder: Path, records: Iterable[SessionRecord], slug: str, include_events: bool,
                  columns: dict[str, tuple[str, ...]] = TABLE_COLUMNS) -> tuple[dict, bool]:
    """The three tables (and the event log) of some sessions into ``folder``, and a fourth of retention
    probes when any session has them; (counts, any simulated)."""
    folder.mkdir(parents=True, exist_ok=True)
    tables = {kind: Table(folder / dataset.table_name(slug, kind), names) for kind, names in columns.items()}
    counts = dict.fromkeys(tables, 0) | {"events": 0}
    simulated = False
    events_file = open_events(folder) if include_events else None
    try:
        for record in records:
            simulated = simulated or record.simulated
            trials, probes = trial_rows(record), probe_rows(record)
            for row in trials:
                tables["trials"].write(row)
            if probes and "probes" not in tables:
                tables["probes"] = Table(folder / dataset.table_name(slug, "probes"), PROBE_COLUMNS)
                counts["probes"] = 0
            for row in probes:
                tables["probes"].write(row)
                counts["probes"] += 1
            tables["sessions"].write(session_row(record, trials, probes))
            counts["trials"] += len(trials)
            counts["sessions"] += 1
            answers = questionnaire_row(record)
            if answers:
                tables["questionnaires"].write(answers)
                counts["questionnaires"] += 1
            if events_file:
                for event in record.events:
                    events_file.write(event_line(record, event))
                counts["events"] += len(record.events)
    finally:
        for table in tables.values():
            table.close()
        if events_file:
            events_file.close()
    return counts, simulated


def _write_json(path: Path, document: Any, sort_keys: bool = False) -> None:
    path.write_text(json.dumps(document, indent=2, sort_keys=sort_keys, ensure_ascii=False) + "\n", encoding="utf-8")


def _write_codebook(out: Path, slug: str, tables: dict[str, tuple[str, ...]] = TABLE_COLUMNS) -> None:
    (out / dataset.CODEBOOK).parent.mkdir(parents=True, exist_ok=True)
    with (out / dataset.CODEBOOK).open("w", newline="", encoding="utf-8") as file:
        writer = SafeWriter(file)
        writer.writerow(["file", "column", "description"])
        for kind, columns in tables.items():
            for column in columns:
                writer.writerow([f"{dataset.DATA_FOLDER}/{dataset.table_name(slug, kind)}", column, DESCRIPTIONS[column]])
        writer.writerow(["*.csv", "(every text cell)", SPREADSHEET_SAFETY])
