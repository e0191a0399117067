"""A simulated run's export written from its batches' arrays, a whole column at a time.

``export.write_export`` builds each session's event log and turns every event into a JSON
line and every trial into a CSV row, one value at a time; for a large run that is most of the
command's time. This writer writes the same files, byte for byte (tests compare them), from
the arrays the batches already hold:

- each column's distinct values are formatted once, by the functions the event-based writer
  uses (``export.cell_text`` and ``export.csv_field`` for table cells, ``json.dumps`` for event
  values), and each row picks its text by index;
- the tables' columns are export's own lists; each event's keys, in order, are read from one
  session's log as the batch's event builders write it;
- sessions go out in chunks of ``WRITE_CHUNK``, so memory stays bounded however many there are,
  and a thread of its own writes each chunk to the files while the next one is formatted.

Set-ups it does not cover are written by the event-based writer instead (``write_run``): a batch
without the recorded need levels, an event key or a table column this writer has no array for.
"""

from __future__ import annotations

import json
import queue
import threading
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from json.encoder import encode_basestring_ascii  # what json.dumps encodes text with (ensure_ascii)
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from babblelab import dataset, export
from babblelab.mind.feedback import EXPRESSIONS
from babblelab.session import events as ev
from babblelab.session.engine import END_REASONS
from babblelab.simulate.batch import TRIAL_EVENTS, view_of
from babblelab.simulate.run import participant_pseudonym, records, session_pseudonym

if TYPE_CHECKING:
    from babblelab.simulate.batch import BatchResult
    from babblelab.simulate.run import SimulationRun

WRITE_CHUNK = 1000  # sessions formatted at once: about 25 MB of text with the default study


class NotCovered(Exception):
    """The run has something this writer has no array for; the event-based writer writes it."""


@dataclass(frozen=True)
class Coded:
    """A column of texts: per row, an index into a table of distinct texts."""

    codes: np.ndarray
    texts: list[str]


Part = str | Coded  # a piece of every row: the same text in each, or a coded column


def coded(values: np.ndarray, texts_of: Callable[[list], list[str]], value_of: Callable[[Any], Any] | None = None) -> Coded:
    """The texts of ``values``: ``texts_of`` is given each distinct value once, as the Python
    scalar ``tolist`` makes of it, or what ``value_of`` makes of that."""
    codes, scalars = distinct(values)
    return Coded(codes, texts_of(scalars if value_of is None else list(map(value_of, scalars))))


def distinct(values: np.ndarray) -> tuple[np.ndarray, list]:
    """(per value, the index of its distinct value; the distinct values as Python scalars)."""
    values = np.ascontiguousarray(values).reshape(-1)
    if values.dtype.kind in "iub" and len(values):
        low = int(values.min())
        span = int(values.max()) - low + 1
        if span <= 4 * len(values) + 64:  # small integers (codes, counts): a table instead of a sort
            kept, codes = _present(values.astype(np.intp) - low, span)
            return codes, (kept + low).astype(values.dtype).tolist()
    # Floats are told apart by their bits, so -0.0 and 0.0 (equal as numbers) keep their own texts.
    keys = values.view(np.int64) if values.dtype == np.float64 else values
    kept, codes = np.unique(keys, return_inverse=True)
    return codes.reshape(-1), kept.view(values.dtype).tolist()


def _present(keys: np.ndarray, span: int) -> tuple[np.ndarray, np.ndarray]:
    """The distinct keys (0 <= key < span) in order, and each key's rank among them."""
    seen = np.zeros(span, dtype=bool)
    seen[keys] = True
    kept = np.flatnonzero(seen)
    rank = np.empty(span, dtype=np.intp)
    rank[kept] = np.arange(len(kept))
    return kept, rank[keys]


def rendered(parts: Sequence[Part], rows: int) -> str:
    """The text of ``rows`` rows, each the concatenation of its pieces of ``parts``."""
    # One join of every piece: joining each row first would copy the whole text twice. The pieces
    # are laid out row by row with one slice assignment per column, at C speed: interleaving them
    # with zip and chain cost about as much again as the join's copy (9 against 5 ms a chunk).
    columns = _columns(parts, rows)
    pieces = [""] * (rows * len(columns))
    for k, column in enumerate(columns):
        pieces[k::len(columns)] = column
    return "".join(pieces)


def rendered_rows(parts: Sequence[Part], rows: int) -> list[str]:
    columns = _columns(parts, rows)
    return columns[0] if len(columns) == 1 else list(map("".join, zip(*columns)))


def _columns(parts: Sequence[Part], rows: int) -> list[list[str]]:
    return [np.array(slot.texts, dtype=object)[slot.codes].tolist() for slot in _slots(parts, rows)]


@dataclass
class _Run:
    """Neighbouring columns (each with the constant text before it) joined into one: each row's
    code is that of its tuple of texts, among the tuples that occur."""

    pieces: list[tuple[str, Coded]]
    codes: np.ndarray
    tuples: int

    def joined(self, part: Coded, before: str, most: int) -> bool:
        """Takes ``part`` in when at most ``most`` tuples then occur; False (and unchanged) if not."""
        if part.codes is self.pieces[-1][1].codes:  # the same rows' texts: no new tuples
            self.pieces.append((before, part))
            return True
        if max(self.tuples, len(part.texts)) > most:  # each text occurs in some row: no fewer tuples
            return False
        width = len(part.texts)
        keys = self.codes.astype(np.int64) * width + part.codes
        span = self.tuples * width
        kept, codes = _present(keys, span) if span <= 4 * len(keys) + 64 else np.unique(keys, return_inverse=True)
        if len(kept) > most:
            return False
        self.pieces.append((before, part))
        self.codes, self.tuples = codes.reshape(-1), len(kept)
        return True

    def column(self, after: str) -> Coded:
        """The run as one column, its texts built once per tuple from any row that has it."""
        row_of = np.empty(self.tuples, dtype=np.intp)
        row_of[self.codes] = np.arange(len(self.codes))  # any row with a tuple spells it
        last = len(self.pieces) - 1
        columns = [np.array([before + text + (after if k == last else "") for text in part.texts],
                            dtype=object)[part.codes[row_of]].tolist()
                   for k, (before, part) in enumerate(self.pieces)]
        return Coded(self.codes, columns[0] if len(columns) == 1 else list(map("".join, zip(*columns))))


def _slots(parts: Sequence[Part], rows: int) -> list[Coded]:
    """``parts`` as few coded columns: each constant text joins a neighbouring column, and
    neighbouring columns join while few tuples of their texts occur in the rows. A column costs
    a string per row when rendered; a joined one, a string per tuple that occurs."""
    most = max(rows // 4, 16)
    runs: list[_Run] = []
    between = ""
    for part in parts:
        if isinstance(part, str):
            between += part
            continue
        assert len(part.codes) == rows, "every coded column has one code per row"
        if not runs or not runs[-1].joined(part, between, most):
            runs.append(_Run([(between, part)], part.codes, len(part.texts)))
        between = ""
    if not runs:
        return [Coded(np.zeros(rows, dtype=np.intp), [between])]
    return [run.column(between if run is runs[-1] else "") for run in runs]


def _csv_row(cells: Iterable[Part]) -> list[Part]:
    parts: list[Part] = []
    for cell in cells:
        parts += [cell, export.CSV_DELIMITER]
    parts[-1] = export.CSV_LINE_END
    return parts


def _json_object(items: Iterable[tuple[str, Sequence[Part]]]) -> list[Part]:
    item, key = export.JSON_SEPARATORS
    parts: list[Part] = ["{"]
    for name, value in items:
        parts += [_json(name), key, *value, item]
    parts[-1:] = ["}"] if len(parts) > 1 else ["{", "}"]
    return parts


def _json_list(columns: np.ndarray, value_of: Callable[[Any], Any] | None = None) -> list[Part]:
    """A JSON list per row of ``columns`` (rows, items)."""
    return _joined(columns, _jsons, value_of, export.JSON_SEPARATORS[0], "[", "]")


def _joined(columns: np.ndarray, texts_of: Callable[[list], list[str]], value_of: Callable[[Any], Any] | None,
            between: str, opening: str = "", closing: str = "") -> list[Part]:
    """Per row of ``columns`` (rows, items), its items' texts with ``between`` between them."""
    parts: list[Part] = [opening]
    for k in range(columns.shape[1]):
        parts += [coded(columns[:, k], texts_of, value_of), between]
    if columns.shape[1]:
        parts.pop()  # the last ``between``
    return [*parts, closing]


def _json(value: Any) -> str:
    return json.dumps(value, separators=export.JSON_SEPARATORS)


def _jsons(values: list) -> list[str]:
    """``_json`` of each value. Text goes through json's own string encoder; numbers, flags and
    None through one ``json.dumps`` of the list, split at its separators (their texts hold none)."""
    types = set(map(type, values))
    if types <= {str}:
        return list(map(encode_basestring_ascii, values))
    if types <= {int, float, bool, type(None)}:
        return _json(values)[1:-1].split(export.JSON_SEPARATORS[0]) if values else []
    return list(map(_json, values))


def _cell(value: Any) -> str:
    return export.csv_field(export.cell_text(value))


def _cells(values: list) -> list[str]:
    return export.csv_fields(list(map(export.cell_text, values)))


class _Chunk:
    """Sessions ``low .. high − 1`` of one batch; its trial rows in session-then-trial order."""

    def __init__(self, batch: BatchResult, low: int, high: int, seed: int):
        self.batch, self.low, self.high, self.sessions = batch, low, high, high - low
        self.iterations = batch.iterations[low:high]
        if not self.iterations.all():
            raise NotCovered("a session without trials")
        running = np.arange(batch.trials["reward"].shape[0])[:, None] < self.iterations
        self.session_of_row, self.trial_of_row = np.nonzero(running.T)
        self.rows = len(self.trial_of_row)
        self.column_of_row = self.session_of_row + low
        self.ids = batch.sessions[low:high].tolist()
        self._distinct: dict[str, tuple[np.ndarray, list]] = {}
        self._pseudonyms = ([session_pseudonym(seed, i) for i in self.ids], [participant_pseudonym(seed, i) for i in self.ids])
        self._texts: dict[Callable, tuple[list[str], list[str]]] = {}

    def pseudonyms(self, texts_of: Callable[[list], list[str]]) -> tuple[list[str], list[str]]:
        """The texts of the sessions' and the participants' pseudonyms (made once per format)."""
        if texts_of not in self._texts:
            self._texts[texts_of] = (texts_of(self._pseudonyms[0]), texts_of(self._pseudonyms[1]))
        return self._texts[texts_of]

    def trial(self, name: str) -> np.ndarray:
        if name not in self.batch.trials:
            raise NotCovered(f"the batch has no {name!r} column")
        return self.batch.trials[name][self.trial_of_row, self.column_of_row]

    def coded(self, name: str, texts_of: Callable[[list], list[str]], value_of: Callable[[Any], Any] | None = None) -> Coded:
        """A trial column's texts (its distinct values found once, for the tables and the log alike)."""
        if name not in self._distinct:
            self._distinct[name] = distinct(self.trial(name))
        codes, scalars = self._distinct[name]
        return Coded(codes, texts_of(scalars if value_of is None else list(map(value_of, scalars))))

    def recorded(self, levels: np.ndarray | None) -> np.ndarray:
        if levels is None:
            raise NotCovered("the batch did not record need levels")
        return levels[self.trial_of_row, self.column_of_row]

    def each_trial(self, texts_by_trial: list[str]) -> Coded:
        return Coded(self.trial_of_row, texts_by_trial)

    @cached_property
    def vocabulary(self) -> tuple[np.ndarray, list[str]]:
        """(sessions, size) indices into the distinct words of these sessions' vocabularies."""
        vocabulary = self.batch.vocabulary
        indexed = getattr(vocabulary, "indexed", None)
        if indexed is not None:
            return indexed(self.low, self.high)
        words = [vocabulary[i] for i in range(self.low, self.high)]
        distinct = sorted({word for row in words for word in row})
        index = {word: k for k, word in enumerate(distinct)}
        return np.array([[index[word] for word in row] for row in words]), distinct

    def words(self, texts_of: Callable[[list], list[str]]) -> Coded:
        """Each trial's babbled word; its index is into its own session's vocabulary."""
        indices, words = self.vocabulary
        if "word in the vocabularies" not in self._distinct:
            self._distinct["word in the vocabularies"] = distinct(indices[self.session_of_row, self.trial("word")])
        codes, scalars = self._distinct["word in the vocabularies"]
        return Coded(codes, texts_of([words[k] for k in scalars]))

    def vocabularies(self, as_text: Callable[[np.ndarray, Callable[[int], str]], list[Part]]) -> list[str]:
        """Per session, the text ``as_text`` makes of its words (their indices and the word of an index)."""
        indices, words = self.vocabulary
        return rendered_rows(as_text(indices, words.__getitem__), self.sessions)

    @cached_property
    def end_codes(self) -> np.ndarray:
        return self.batch.trials["end_reason"][self.iterations - 1, np.arange(self.low, self.high)]

    def metric(self, name: str) -> np.ndarray:
        return self.batch.metrics[name][self.low:self.high]


def _trial_cells(chunk: _Chunk, caregiver: str) -> dict[str, Part]:
    """The trials table's cells, as the event-based writer's ``trial_rows`` gives them."""
    study = chunk.batch.study
    expression = chunk.coded("expression", _cells, lambda code: EXPRESSIONS[code])
    return {
        **_labels(chunk, caregiver, chunk.session_of_row),
        "iteration": chunk.coded("iteration", _cells),
        "need": chunk.coded("need", _cells, lambda code: study.needs[code]),
        "word": chunk.words(_cells),
        "p_word": chunk.coded("p_word", _cells),
        "word_known": chunk.coded("word_known", _cells, bool),
        "word_paid_off": chunk.coded("word_paid_off", _cells, bool),
        "object": chunk.coded("object", _cells, lambda code: study.objects[code].id),
        "reward": chunk.coded("reward", _cells),
        "mar": chunk.coded("mar", _cells),
        "expression": expression,
        "sound": expression,
        "predicted_need": chunk.coded("predicted_need",
                                _cells, lambda code: study.needs[code] if code >= 0 else None),
        "prompted_at": _cell(None),  # a simulated session has no clock
        "given_at": _cell(None),
        "reaction_time_ms": _cell(None),
    }


def _labels(chunk: _Chunk, caregiver: str, session_of_row: np.ndarray) -> dict[str, Part]:
    """The cells that a session's row and its trials' rows share: whose, which condition, how run."""
    batch = chunk.batch
    return {"study": _cell(batch.study.slug), "study_version": _cell(None),
            "participant": Coded(session_of_row, chunk.pseudonyms(_cells)[1]),
            "session": Coded(session_of_row, chunk.pseudonyms(_cells)[0]),
            "condition": _cell(batch.condition), "feedback": _cell(batch.feedback), "pilot": _cell(False),
            "simulated": _cell(True), "perception": _cell(batch.perception), "caregiver": _cell(caregiver),
            "policy": _cell(batch.policy), "seed": _cell(batch.seed)}


def _session_cells(chunk: _Chunk, caregiver: str) -> dict[str, Part]:
    """The sessions table's cells, as the event-based writer's ``session_row`` gives them."""
    each_session = np.arange(chunk.sessions)
    converged = chunk.metric("converged")
    return {
        **_labels(chunk, caregiver, each_session),
        # the space-separated words, then made a cell
        "vocabulary": Coded(each_session, _cells(chunk.vocabularies(lambda indices, word: _joined(indices, list, word, " ")))),
        "iterations": coded(chunk.iterations, _cells),
        "end_reason": coded(chunk.end_codes, _cells, lambda code: END_REASONS[code] if code else export.NOT_ENDED),
        "mean_reward": coded(chunk.metric("mean_reward"), _cells),
        "terminal_accuracy": coded(chunk.metric("terminal_accuracy"), _cells),
        "human_accuracy": coded(chunk.metric("human_accuracy"), _cells),
        "converged": coded(converged, _cells),
        "convergence_time": coded(chunk.metric("convergence_time"),
                                  _cells, lambda time: None if time != time else int(time)),
        "censored": coded(~converged, _cells),
        "mar_auc": coded(chunk.metric("mar_auc"), _cells),
        "started_at": _cell(None),
        "ended_at": _cell(None),
        "completion_code": _cell(None),
        "programme_session": _cell(None),
        "retention_probes": _cell(0),  # retention probes belong to programmes, whose export this is not
        "retention_accuracy": _cell(None),
    }


def _table_parts(columns: Sequence[str], cells: dict[str, Part]) -> list[Part]:
    missing = [name for name in columns if name not in cells]
    if missing:
        raise NotCovered(f"no array for the columns {', '.join(missing)}")
    return _csv_row(cells[name] for name in columns)


def _trial_event_values(chunk: _Chunk) -> dict[str, dict[str, Sequence[Part]]]:
    """Per trial event type, the JSON text of each data key, as the batch's event builders log them."""
    batch, study = chunk.batch, chunk.batch.study
    iteration: list[Part] = [chunk.coded("iteration", _jsons)]
    expression: list[Part] = [chunk.coded("expression", _jsons, lambda code: EXPRESSIONS[code])]
    return {
        "need_expressed": {"iteration": iteration,
                           "need": [chunk.coded("need", _jsons, lambda code: study.needs[code])],
                           "ticks": [chunk.coded("ticks", _jsons)],
                           "levels": _json_list(chunk.recorded(batch.levels)),
                           "motivation": _json_list(chunk.recorded(batch.motivation))},
        "babbled": {"iteration": iteration, "word": [chunk.words(_jsons)],
                    "p_word": [chunk.coded("p_word", _jsons)],
                    "word_known": [chunk.coded("word_known", _jsons, bool)]},
        "object_given": {"iteration": iteration,
                         "object": [chunk.coded("object", _jsons, lambda code: study.objects[code].id)],
                         "view": [chunk.coded("view_seed", _jsons, view_of)],
                         "reaction_time_ms": [_json(None)]},
        "outcome": {"iteration": iteration, "reward": [chunk.coded("reward", _jsons)],
                    "expression": expression, "sound": expression,
                    "satisfied_need": [chunk.coded("satisfied_need", _jsons, lambda code: study.needs[code])],
                    "predicted_need": [chunk.coded("predicted_need",
                                             _jsons, lambda code: study.needs[code] if code >= 0 else None)],
                    "mar": [chunk.coded("mar", _jsons)]},
    }


@dataclass(frozen=True)
class _EventShape:
    """How one batch's event builders lay out their data: each event type's keys in order, and
    the session_started values its sessions share."""

    keys: dict[str, list[str]]
    started: dict[str, Any]

    @classmethod
    def of(cls, batch: BatchResult) -> _EventShape:
        if batch.levels is None or batch.motivation is None:
            raise NotCovered("the batch did not record need levels")
        log = batch.events(0)
        types = [event.type for event in log]
        trials = int(batch.iterations[0])
        ended = ["session_ended"] if batch.trials["end_reason"][trials - 1, 0] else []
        if types != ["session_started", *TRIAL_EVENTS * trials, *ended]:
            raise NotCovered(f"a session's log is not session_started, {', '.join(TRIAL_EVENTS)} per trial, "
                             "then session_ended if it ended")
        keys = {event.type: list(event.data) for event in reversed(log)}
        keys.setdefault("session_ended", list(ev.session_ended(1, 1)))
        return cls(keys, log[0].data)


_PER_SESSION_START_KEYS = ("session_index", "vocabulary")  # the other session_started values are the batch's


def _data(shape: _EventShape, kind: str, values: Mapping[str, Sequence[Part]]) -> list[Part]:
    missing = [key for key in shape.keys[kind] if key not in values]
    if missing:
        raise NotCovered(f"no array for the {kind} keys {', '.join(missing)}")
    return _json_object((key, values[key]) for key in shape.keys[kind])


def _event_line(chunk: _Chunk, session_of_row: np.ndarray, seq: Part, kind: str, data: list[Part]) -> list[Part]:
    sessions, participants = chunk.pseudonyms(_jsons)
    fields: dict[str, Sequence[Part]] = {
        "study": [_json(chunk.batch.study.slug)], "session": [Coded(session_of_row, sessions)],
        "participant": [Coded(session_of_row, participants)], "seq": [seq], "type": [_json(kind)],
        "at": [_json(None)],  # a simulated session has no clock
        "data": data}
    return [*_json_object((name, fields[name]) for name in export.EVENT_LINE_FIELDS), "\n"]


def _session_lines(chunk: _Chunk, shape: _EventShape) -> tuple[list[str], list[str]]:
    """Each session's session_started line and its session_ended line."""
    each_session = np.arange(chunk.sessions)
    batch = chunk.batch
    started: dict[str, Sequence[Part]] = {key: [_json(value)] for key, value in shape.started.items() if key not in _PER_SESSION_START_KEYS}
    started["session_index"] = [Coded(each_session, _jsons(chunk.ids))]
    started["vocabulary"] = [Coded(each_session, chunk.vocabularies(_json_list))]
    last = chunk.iterations - 1
    columns = np.arange(chunk.low, chunk.high)
    ended = {"iteration": [coded(batch.trials["iteration"][last, columns], _jsons)],
             "reason": [coded(chunk.end_codes, _jsons, lambda code: END_REASONS[code])]}
    per_trial = len(TRIAL_EVENTS)
    end_seq = Coded(each_session, _jsons([1 + per_trial * n for n in chunk.iterations.tolist()]))
    return (rendered_rows(_event_line(chunk, each_session, _json(0), "session_started",
                                      _data(shape, "session_started", started)), chunk.sessions),
            rendered_rows(_event_line(chunk, each_session, end_seq, "session_ended",
                                      _data(shape, "session_ended", ended)), chunk.sessions))


def _events_parts(chunk: _Chunk, shape: _EventShape) -> list[Part]:
    """Every event line of the chunk's sessions, in log order, as pieces of its trial rows: the
    first trial of a session carries its session_started line, the last its session_ended."""
    started, ended = _session_lines(chunk, shape)
    first = chunk.trial_of_row == 0
    last = chunk.trial_of_row == chunk.iterations[chunk.session_of_row] - 1
    finished = (chunk.end_codes > 0)[chunk.session_of_row]
    parts: list[Part] = [Coded(np.where(first, chunk.session_of_row + 1, 0), ["", *started])]
    values = _trial_event_values(chunk)
    steps = int(chunk.trial_of_row.max()) + 1
    for k, kind in enumerate(TRIAL_EVENTS):
        seq = chunk.each_trial(_jsons([1 + len(TRIAL_EVENTS) * t + k for t in range(steps)]))
        parts += _event_line(chunk, chunk.session_of_row, seq, kind, _data(shape, kind, values[kind]))
    parts.append(Coded(np.where(last & finished, chunk.session_of_row + 1, 0), ["", *ended]))
    return parts


@dataclass
class _Written:
    trials: str
    sessions: str
    events: str
    event_count: int


def _chunk_text(chunk: _Chunk, caregiver: str, shape: _EventShape) -> _Written:
    events = rendered(_events_parts(chunk, shape), chunk.rows)
    count = chunk.sessions + len(TRIAL_EVENTS) * chunk.rows + int((chunk.end_codes > 0).sum())
    return _Written(rendered(_table_parts(export.TRIAL_COLUMNS, _trial_cells(chunk, caregiver)), chunk.rows),
                    rendered(_table_parts(export.SESSION_COLUMNS, _session_cells(chunk, caregiver)), chunk.sessions),
                    events, count)


def _chunks(run: SimulationRun) -> Iterable[_Chunk]:
    for batches in run.batches.values():
        for batch in batches:
            for low in range(0, len(batch.sessions), WRITE_CHUNK):
                yield _Chunk(batch, low, min(low + WRITE_CHUNK, len(batch.sessions)), run.seed)


def write_run(out_dir: str | Path, run: SimulationRun, *, name: str, study: Any = None,
              materials: dict[str, Any] | None = None, progress: Callable[[int], Any] | None = None) -> dict:
    """Write ``run``'s export (the Psych-DS dataset of ``export.write_export``); ``progress(n)``
    after every n sessions written. From the batches' arrays when this writer covers them all,
    else from the sessions' event records."""
    shapes = _shapes(run)
    if shapes is None:
        return export.write_export(out_dir, counted(records(run), progress), name=name, study=study,
                                   materials=materials)
    return _write_arrays(Path(out_dir), run, shapes, name=name, study=study, materials=materials, progress=progress)


def covers(run: SimulationRun) -> bool:
    """Whether ``write_run`` writes this run from its arrays (else from its event records)."""
    return _shapes(run) is not None


def _shapes(run: SimulationRun) -> dict[int, _EventShape] | None:
    """Each batch's event shape, or None when this writer does not cover the run (checked
    before anything is written: one session of each condition has every piece of a chunk)."""
    try:
        shapes = {id(batch): _EventShape.of(batch) for batches in run.batches.values() for batch in batches}
        for batches in run.batches.values():
            _chunk_text(_Chunk(batches[0], 0, 1, run.seed), run.caregiver, shapes[id(batches[0])])
    except NotCovered:
        return None
    return shapes


def _write_arrays(out: Path, run: SimulationRun, shapes: dict[int, _EventShape], *, name: str, study: Any,
                  materials: dict[str, Any] | None, progress: Callable[[int], Any] | None) -> dict:
    folder = out / dataset.DATA_FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    slug = study.slug if study is not None else run.study.slug
    tables = {kind: export.Table(folder / dataset.table_name(slug, kind), columns)
              for kind, columns in export.TABLE_COLUMNS.items()}
    counts = dict.fromkeys(tables, 0) | {"events": 0}
    try:
        with export.open_events(folder) as events, _WritingBehind() as behind:
            for chunk in _chunks(run):
                written = _chunk_text(chunk, run.caregiver, shapes[id(chunk.batch)])
                behind.write([(tables["trials"].file, written.trials), (tables["sessions"].file, written.sessions),
                              (events, written.events)])
                counts["trials"] += chunk.rows
                counts["sessions"] += chunk.sessions
                counts["events"] += written.event_count
                if progress is not None:
                    progress(chunk.sessions)
    finally:
        for table in tables.values():
            table.close()
    export.write_dataset_files(out, slug, export.TABLE_COLUMNS, counts, True, name=name, study=study,
                               materials=materials)
    return counts


class _WritingBehind:
    """The files' writes in a thread of their own: the next chunk is formatted while the system
    copies the last one to the file (a write lets go of the interpreter's lock while it waits).
    At most ``depth`` chunks wait, so memory stays bounded."""

    def __init__(self, depth: int = 2):
        self._waiting: queue.Queue[list[tuple[TextIO, str]] | None] = queue.Queue(maxsize=depth)
        self._failure: Exception | None = None
        self._thread = threading.Thread(target=self._drain, name="export writer", daemon=True)

    def __enter__(self) -> _WritingBehind:
        self._thread.start()
        return self

    def write(self, texts: list[tuple[TextIO, str]]) -> None:
        self._raise_failure()
        self._waiting.put(texts)

    def __exit__(self, *exception) -> None:
        self._waiting.put(None)
        self._thread.join()
        if exception[0] is None:
            self._raise_failure()

    def _drain(self) -> None:
        while (texts := self._waiting.get()) is not None:
            if self._failure is not None:
                continue  # keep taking chunks so the formatter is never left waiting
            try:
                for file, text in texts:
                    file.write(text)
            except Exception as failure:  # a full disk, say: raised in the formatting thread
                self._failure = failure

    def _raise_failure(self) -> None:
        if self._failure is not None:
            raise self._failure


def counted(items: Iterable, progress: Callable[[int], Any] | None):
    """``items``, calling ``progress(1)`` after each one has been written (the writer asks for the next)."""
    for item in items:
        yield item
        if progress is not None:
            progress(1)
