"""Participants' observed trials as arrays a caregiver model can replay.

An export (read by the analysis loader, the one ``babblelab analyze`` uses) or a simulated batch
becomes :class:`Choices`: per session, the word the robot said, the object the participant gave,
the reward and the expression shown, as (trials × sessions) integer arrays. A participant with
several sessions owns several columns; each session is replayed from a fresh model (a new robot
brings new words), and the participant's log-likelihood is the sum over them.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from babblelab.errors import UserError
from babblelab.mind.feedback import EXPRESSIONS

if TYPE_CHECKING:
    from babblelab.study.config import Study


@dataclass(frozen=True)
class Choices:
    """Observed trials; column s of every (T, S) array is session s, ``valid[t, s]`` marks real trials."""

    study: Study  # the sessions ran under it
    participants: tuple[str, ...]      # P participant ids, in order of first appearance
    conditions: tuple[str, ...]        # condition of each participant
    feedback: tuple[str, ...]          # dot / nondot / … of each participant
    participant_of: np.ndarray         # (S,) participant index of each session
    vocabularies: tuple[tuple[str, ...], ...]  # (S,) the robot's words in each session
    word: np.ndarray                   # (T, S) word index into that session's vocabulary
    object: np.ndarray                 # (T, S) object index into study.objects
    reward: np.ndarray                 # (T, S) +1 / -1 (0 where not valid)
    expression: np.ndarray             # (T, S) index into EXPRESSIONS
    need: np.ndarray                   # (T, S) need index (only the oracle may read it)
    iteration: np.ndarray              # (T, S) the trial's iteration number (from 1)
    valid: np.ndarray                  # (T, S) bool
    simulated: bool = False
    notes: tuple[str, ...] = ()        # how the data were read (e.g. which study config)

    @property
    def n_participants(self) -> int:
        return len(self.participants)

    @property
    def n_sessions(self) -> int:
        return len(self.participant_of)

    def trials_per_participant(self) -> np.ndarray:
        return np.bincount(self.participant_of, weights=self.valid.sum(axis=0),
                           minlength=self.n_participants).astype(int)

    def subset(self, participants: np.ndarray) -> Choices:
        """The choices of the participants at the given indices (renumbered 0 … len − 1)."""
        participants = np.asarray(participants, dtype=np.int64)
        keep = np.flatnonzero(np.isin(self.participant_of, participants))
        renumber = np.full(self.n_participants, -1, dtype=np.int64)
        renumber[participants] = np.arange(len(participants))
        columns = {name: getattr(self, name)[:, keep]
                   for name in ("word", "object", "reward", "expression", "need", "iteration", "valid")}
        return Choices(self.study, tuple(self.participants[p] for p in participants),
                       tuple(self.conditions[p] for p in participants), tuple(self.feedback[p] for p in participants),
                       renumber[self.participant_of[keep]], tuple(self.vocabularies[s] for s in keep),
                       simulated=self.simulated, notes=self.notes, **columns)


def study_for_export(folder: Path, config: str | None, objects_seen: set[str], notes: list[str]):
    """The study an export ran under: ``--config``, else the export's ``materials/study.json``
    (or ``study.json`` of older exports), else the built-in demo study when its objects cover
    every object given (otherwise a clear error)."""
    from babblelab.study import default_study, load_study
    from babblelab.study.config import _validate

    stored = [path for path in (folder / "materials" / "study.json", folder / "study.json") if path.is_file()]
    if config:
        study = load_study(config)
    elif stored:
        try:
            document = json.loads(stored[0].read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
            raise UserError(f"{stored[0]} is not readable JSON: {error}") from None
        study = _validate(document, source=str(stored[0]))
    else:
        study = default_study()
        notes.append("the export carries no study config: the built-in demo study's objects and end rule are "
                     "used (pass --config STUDY.toml for the study the sessions ran under)")
    unknown = sorted(objects_seen - {o.id for o in study.objects})
    if unknown:
        raise UserError(f"the export gives object(s) {', '.join(unknown)} that the study does not have; "
                        "pass the study's config with --config")
    return study


def choices_from_export(source: str, *, study_slug: str | None = None, config: str | None = None,
                        include_pilot: bool = False, include_simulated: bool | None = None) -> Choices:
    """Read an export folder with the analysis loader and turn its trials into :class:`Choices`."""
    from babblelab.tables.load import load_source, select_sessions

    data = select_sessions(load_source(source, study_slug), include_pilot=include_pilot,
                           include_simulated=include_simulated)
    trials = data.trials
    if trials.empty:  # sessions but no trial rows: nothing to fit (it ended in "cannot convert float NaN")
        raise UserError(f"{source}: trials.csv has no trials of study {data.study!r} to fit")
    missing = [c for c in ("participant", "word", "object", "expression") if (trials[c].str.strip() == "").any()]
    if missing:
        raise UserError(f"trials.csv has empty {', '.join(missing)} cells: the fit needs every trial's "
                        "participant, word, object and expression")
    notes = list(data.notes)
    study = study_for_export(Path(source), config, set(trials["object"]), notes)
    return replace(_choices(study, data.sessions, trials, simulated=data.simulated), notes=tuple(notes))


def _choices(study: Study, sessions: pd.DataFrame, trials: pd.DataFrame, simulated: bool) -> Choices:
    trials = trials.sort_values(["session", "iteration"], kind="stable")
    sessions = sessions[sessions["session"].isin(set(trials["session"]))]
    participant_ids = _participants(sessions)
    order = {p: i for i, p in enumerate(participant_ids)}
    by_participant = sessions.drop_duplicates("participant").set_index("participant")
    session_ids = list(sessions["session"])
    column = {s: i for i, s in enumerate(session_ids)}
    vocabularies = tuple(_vocabulary(row, trials) for _, row in sessions.iterrows())
    counts = trials.groupby("session").size()
    n_trials, n_sessions = int(counts.max()), len(session_ids)
    arrays: dict[str, Any] = {name: np.zeros((n_trials, n_sessions), dtype=np.int64)
              for name in ("word", "object", "reward", "expression", "need", "iteration")}
    valid = np.zeros((n_trials, n_sessions), dtype=bool)
    objects = {o.id: i for i, o in enumerate(study.objects)}
    for session, rows in trials.groupby("session", sort=False):
        s = column[session]
        n = len(rows)
        words = {w: i for i, w in enumerate(vocabularies[s])}
        arrays["word"][:n, s] = [words[w] for w in rows["word"]]
        arrays["object"][:n, s] = [objects[o] for o in rows["object"]]
        arrays["reward"][:n, s] = np.sign(rows["reward"].to_numpy())
        arrays["expression"][:n, s] = [_expression_index(e) for e in rows["expression"]]
        arrays["need"][:n, s] = [study.needs.index(h) if h in study.needs else 0 for h in rows["need"]]
        arrays["iteration"][:n, s] = rows["iteration"].to_numpy().astype(np.int64)
        valid[:n, s] = True
    return Choices(
        study=study, participants=tuple(participant_ids),
        conditions=tuple(by_participant.loc[p, "condition"] for p in participant_ids),
        feedback=tuple(by_participant.loc[p, "feedback"] for p in participant_ids),
        participant_of=np.array([order[p] for p in _participant_column(sessions)], dtype=np.int64),
        vocabularies=vocabularies, valid=valid, simulated=simulated, **arrays,
    )


def _participant_column(sessions: pd.DataFrame) -> list[str]:
    """Participant of each session; an export without participant ids counts each session as one."""
    return [p if p.strip() else s for p, s in zip(sessions["participant"], sessions["session"])]


def _participants(sessions: pd.DataFrame) -> list[str]:
    return list(dict.fromkeys(_participant_column(sessions)))


def _vocabulary(session: pd.Series, trials: pd.DataFrame) -> tuple[str, ...]:
    words = tuple(session["vocabulary"].split())
    said = trials.loc[trials["session"] == session["session"], "word"]
    if not words:  # an export without the vocabulary column: the words said, in order of first use
        return tuple(dict.fromkeys(said))
    unknown = sorted(set(said) - set(words))
    if unknown:
        raise UserError(f"session {session['session']}: word(s) {', '.join(unknown)} are not in its vocabulary")
    return words


def _expression_index(name: str) -> int:
    if name not in EXPRESSIONS:
        raise UserError(f"trials.csv: unknown expression {name!r}; expressions are {', '.join(EXPRESSIONS)}")
    return EXPRESSIONS.index(name)


def choices_from_batches(batches, participants_prefix: str = "sim") -> Choices:
    """The choices of simulated batches (``simulate.batch.BatchResult``), without writing an export."""
    first = batches[0]
    columns: dict[str, Any] = {name: np.concatenate([b.trials[name].astype(np.int64) for b in batches], axis=1)
               for name in ("word", "object", "reward", "expression", "need", "iteration")}
    valid = columns["reward"] != 0
    for name in columns:
        columns[name] = np.where(valid, columns[name], 0)
    sessions = np.concatenate([b.sessions for b in batches])
    vocabularies = tuple(tuple(b.vocabulary[i]) for b in batches for i in range(len(b.sessions)))
    conditions = tuple(b.condition for b in batches for _ in b.sessions)
    feedback = tuple(b.feedback for b in batches for _ in b.sessions)
    return Choices(
        study=first.study, participants=tuple(f"{participants_prefix}-{int(s)}" for s in sessions),
        conditions=conditions, feedback=feedback, participant_of=np.arange(len(sessions)),
        vocabularies=vocabularies, valid=valid, simulated=True, **columns,
    )
