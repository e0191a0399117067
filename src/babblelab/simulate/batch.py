"""Simulate many sessions at once: the robot and a caregiver model in lockstep.

The robot is ``session.engine.Robot``, the same object the live server drives one session
at a time, so the simulator has no learning code of its own.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from types import SimpleNamespace
from typing import TYPE_CHECKING

import numpy as np

from babblelab import kernels
from babblelab.memory import BlockPool, carve, size_of
from babblelab.session import events as ev
from babblelab.session.engine import END_REASONS, PROMPT_TYPES, REACTION_TYPES, Robot
from babblelab.session.events import Event
from babblelab.session.metrics import session_metrics, summarize, word_paid_off
from babblelab.session.session import view_seeds

if TYPE_CHECKING:
    from babblelab.study.config import Study

# The events of one trial, in order; a session's log is session_started, these per trial, then session_ended.
TRIAL_EVENTS = ("need_expressed", "babbled", "object_given", "outcome")
_TRIAL_FIELDS = ("iteration", "need", "ticks", "word", "p_word", "word_known", "object", "p_object", "reward",
                 "expression", "satisfied_need", "predicted_need", "mar", "end_reason", "view_seed")


@dataclass
class BatchResult:
    study: Study
    condition: str
    feedback: str
    seed: int
    caregiver: str
    perception: str
    policy: str
    sessions: np.ndarray
    vocabulary: Sequence[tuple[str, ...]]
    # name -> (T, S) array; -1 / NaN after a session ends. ``p_object`` is the probability the
    # caregiver model gave the object it chose (NaN for a plugin that gives none).
    trials: dict = field(default_factory=dict)
    levels: np.ndarray | None = None            # (T, S, needs)
    motivation: np.ndarray | None = None

    @cached_property
    def iterations(self) -> np.ndarray:
        return (self.trials["reward"] != 0).sum(axis=0)

    @property
    def end_reasons(self) -> list[str]:
        last = self.iterations - 1
        codes = self.trials["end_reason"][last, np.arange(len(self.sessions))]
        return [END_REASONS[int(c)] for c in codes]

    def rewards(self, i: int) -> np.ndarray:
        return self.trials["reward"][: self.iterations[i], i].astype(float)

    @cached_property
    def metrics(self) -> dict[str, np.ndarray]:
        """Every session's outcomes (``session.metrics.session_metrics``), computed once."""
        end = self.study.end
        # The engine's MAR is the same division of the same whole numbers as mar_matrix's.
        return session_metrics(self.trials["reward"], self.trials["word_paid_off"], end.window, end.criterion,
                               self.trials["mar"])

    @cached_property
    def config_fingerprint(self) -> str:
        return self.study.fingerprint()

    def summary(self, i: int):
        """Session ``i``'s outcomes one at a time: the reference ``metrics`` is tested equal to."""
        n = self.iterations[i]
        end = self.study.end
        return summarize(self.trials["reward"][:n, i], self.trials["word"][:n, i], end.window, end.criterion)

    def events(self, i: int) -> list[Event]:
        """The event log of session ``i``, as the live session would have written it."""
        study, robot_vocabulary = self.study, self.vocabulary[i]
        condition = study.condition(self.condition)
        log = [ev.session_started(study, condition, self.policy, self.perception, self.seed,
                                  int(self.sessions[i]), robot_vocabulary, self.config_fingerprint)]
        types = ["session_started"]
        n = self.iterations[i]
        # Session i's trials, indexed by trial: the event builders read row t of each field.
        trials = SimpleNamespace(**{k: v[:n, i].tolist() for k, v in self.trials.items()})
        if self.levels is None or self.motivation is None:
            raise ValueError("this batch was run with record_levels=False: its event log cannot be rebuilt")
        trials.levels, trials.motivation = self.levels[:n, i], self.motivation[:n, i]
        for t in range(n):
            log += [ev.need_expressed(study, trials, t), ev.babbled(robot_vocabulary, trials, t),
                    ev.object_given(trials.iteration[t], study.objects[int(trials.object[t])].id,
                                    view_of(trials.view_seed[t]), None),
                    ev.outcome(study, trials, t)]
            types += TRIAL_EVENTS
            if trials.end_reason[t]:
                log.append(ev.session_ended(trials.iteration[t], trials.end_reason[t]))
                types.append("session_ended")
        return [Event(seq, kind, data) for seq, (kind, data) in enumerate(zip(types, log))]


def view_of(seed: int) -> dict | None:
    """The logged view of a trial's object: the rendered picture's seed, or None without pictures (seed −1)."""
    return None if seed < 0 else {"kind": "rendered", "seed": int(seed)}


# Small integer types keep the record (T × S per field) cheap to write and to hold; the robot's
# fields are in the types its compiled rules write them in.
_FIELD_TYPES = {**PROMPT_TYPES, "object": np.int8, "p_object": np.float64, **REACTION_TYPES, "view_seed": np.int64}
_ROBOT_FIELDS = (*PROMPT_TYPES, *REACTION_TYPES)

# What a field holds where no trial happened: NaN, 0 (reward, end reason) or -1.
_FILLS = {name: np.nan if _FIELD_TYPES[name] == np.float64 else 0 if name in ("reward", "end_reason") else -1
          for name in _TRIAL_FIELDS}


_RECORD_MEMORY = BlockPool()


def _empty_record(steps: int, n: int, needs: int, with_views: bool, record_levels: bool):
    """The record, unfilled: (trials, levels, motivation), all carved from one block of memory.
    Each trial writes its whole row (values and fills, ``_record``), so the memory is touched
    once, while the row is in the cache; ``_fill_the_rest`` fills the trials after the last
    session ended. Levels and motivation are read only for trials that happened (t < iterations),
    so they need no fill; two floats per need and trial, they are most of a batch's memory."""
    shapes: dict[str, tuple[tuple[int, ...], np.dtype]] = {name: ((steps, n), np.dtype(np.int8 if name == "view_seed" and not with_views else _FIELD_TYPES[name]))
              for name in _TRIAL_FIELDS}
    if record_levels:
        shapes.update(levels=((steps, n, needs), np.dtype(np.float64)), motivation=((steps, n, needs), np.dtype(np.float64)))
    tables = carve(_RECORD_MEMORY.take(size_of(shapes)), shapes)
    if not with_views:
        tables["view_seed"][...] = -1  # no views: every entry says "none"
    levels, motivation = tables.pop("levels", None), tables.pop("motivation", None)
    return tables, levels, motivation


def _fill_the_rest(trials: dict, first: int, with_views: bool) -> None:
    for name in _TRIAL_FIELDS:
        if name != "view_seed" or with_views:
            trials[name][first:] = _FILLS[name]


def _record(trials, levels, motivation, t, rows, prompt, objects, p_object, reaction, seeds):
    """Row ``t`` of the record once some sessions have ended: the values at ``rows``, the fill elsewhere."""
    write, write_by_need = _writers(len(rows), trials["reward"].shape[1])
    for name in PROMPT_TYPES:
        write(trials[name], t, rows, getattr(prompt, name), _FILLS[name])
    for name in REACTION_TYPES:
        write(trials[name], t, rows, getattr(reaction, name), _FILLS[name])
    _record_caregiver(trials, t, rows, objects, p_object, seeds, write)
    if levels is not None:  # read only for trials that happened: no fill
        write_by_need(levels, t, rows, prompt.levels)
        write_by_need(motivation, t, rows, prompt.motivation)


def _record_caregiver(trials, t, rows, objects, p_object, seeds, write=None):
    """The fields of row ``t`` the robot does not write: the caregiver's choice, and the views."""
    write = write or _write_every_row
    write(trials["object"], t, rows, objects, _FILLS["object"])
    write(trials["p_object"], t, rows, p_object, _FILLS["p_object"])
    if seeds is not None:
        write(trials["view_seed"], t, rows, seeds, _FILLS["view_seed"])


def _robot_row(trials, levels, motivation, t: int) -> dict[str, np.ndarray]:
    """Row ``t`` of the record, for the robot to write its fields into while every session runs
    (a copy of each a trial saved). Unrecorded, ``levels`` and ``motivation`` are one (sessions,
    needs) scratch table each, written over every trial."""
    row = {name: trials[name][t] for name in _ROBOT_FIELDS}
    row["levels"] = levels[t] if levels.ndim == 3 else levels
    row["motivation"] = motivation[t] if motivation.ndim == 3 else motivation
    return row


def _writers(rows: int, sessions: int):
    """How row ``t`` of the record gets ``values`` at ``rows`` (and its fill elsewhere), for the
    (trials, sessions) tables, and how ``table[t, rows] = values`` is done for the (trials,
    sessions, needs) ones: whole rows while every session runs (a plain copy), compiled loops
    once some have ended, else NumPy."""
    if rows == sessions:
        return _write_every_row, _write_every_row
    if kernels.on(rows):
        from babblelab.simulate.kernels import write_row, write_rows

        return write_row.compiled(), write_rows.compiled()  # 16 calls a trial: without the wrapper's
    return _fill_and_scatter, _scatter


def _write_every_row(table, t, rows, values, fill=None):
    table[t] = values


def _fill_and_scatter(table, t, rows, values, fill):
    table[t] = fill
    table[t, rows] = values


def _scatter(table, t, rows, values):
    table[t, rows] = values


def _paid_off(words: np.ndarray, rewards: np.ndarray) -> np.ndarray:
    """``word_paid_off`` of the record as int8, compiled for big batches (NumPy's steps widen
    the record's int8 words and run a gather and a scatter per trial)."""
    if kernels.on(words.shape[1]) and words.size:
        from babblelab.simulate.kernels import paid_off

        paid = np.empty(words.shape, dtype=np.int8)
        paid_off(words, rewards, int(words.max()) + 2, paid)
        return paid
    return word_paid_off(words, rewards).astype(np.int8)


def _views(robot: Robot, rows, iteration, objects):
    if not robot.perceiver.needs_views:
        return None, None
    from babblelab.images.render import rendered_view

    seeds = view_seeds(robot.seed, robot.sessions[rows], iteration)
    ids = [robot.study.objects[int(o)].id for o in objects]
    return [rendered_view(obj, int(s)) for obj, s in zip(ids, seeds)], seeds


def run_batch(study: Study, condition: str, caregiver, seed: int, session_ids, perception: str | None = None,
              on_step=None, record_levels: bool = True) -> BatchResult:
    """Run every session of ``session_ids`` to its end rule; ``on_step(done_sessions)`` reports progress.
    ``record_levels=False`` keeps no need levels and motivation (only the event log needs them)."""
    robot = Robot(study, condition, seed, session_ids, perception)
    caregiver.reset(study, seed, robot.sessions, robot.vocabulary)
    return run_trials(robot, caregiver, on_step, record_levels)


def run_trials(robot: Robot, caregiver, on_step=None, record_levels: bool = True,
               attending: np.ndarray | None = None) -> BatchResult:
    """The trials of ``robot``'s sessions with ``caregiver`` (both ready: a new batch, or a
    programme's next session of the same participants) until every session ends. Only the rows
    ``attending`` (default: all) have trials: a programme participant who missed the session
    has none, and neither their robot nor their caregiver changes."""
    study, seed = robot.study, robot.seed
    n, steps, needs = len(robot.sessions), study.end.max_iterations, len(study.needs)
    trials, levels, motivation = _empty_record(steps, n, needs, robot.perceiver.needs_views, record_levels)
    # Where the robot writes the levels and motivation of a trial that every session runs.
    into_levels, into_motivation = ((levels, motivation) if levels is not None and motivation is not None
                                    else (np.empty((n, needs)), np.empty((n, needs))))
    active = np.arange(n) if attending is None else np.flatnonzero(attending)
    for t in range(steps):
        if not len(active):
            _fill_the_rest(trials, t, robot.perceiver.needs_views)
            break
        into = _robot_row(trials, into_levels, into_motivation, t) if len(active) == n else None
        prompt = robot.prompt(active, into)
        objects, p_object = caregiver.draw(active, prompt.iteration, prompt.word, prompt.need)
        views, seeds = _views(robot, active, prompt.iteration, objects)
        reaction = robot.receive(active, objects, views, into)
        caregiver.observe(active, reaction.iteration, prompt.word, objects, reaction.reward, reaction.expression)
        if into is None:
            _record(trials, levels, motivation, t, active, prompt, objects, p_object, reaction, seeds)
        else:
            _record_caregiver(trials, t, active, objects, p_object, seeds)
        finished = reaction.end_reason > 0
        ended = int(np.count_nonzero(finished))
        if ended:  # else the same rows go on: no copy of them
            active = active[~finished]
        if on_step is not None:
            on_step(ended)
    trials["word_paid_off"] = _paid_off(trials["word"], trials["reward"])
    return BatchResult(study, robot.condition.name, robot.condition.feedback, int(seed), caregiver.name, robot.perception,
                       robot.policy.name, robot.sessions, robot.vocabulary, trials, levels, motivation)
