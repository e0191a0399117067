"""Simulated training programmes: the same model participants come back session after session.

Participant p's session k (from 1) is a session of its own (id ``p·K + k − 1``, K sessions per
participant), run by the same trial loop as any batch. Between two sessions:
- the robot keeps what it learned (``Robot.continue_from``) or starts afresh, as the study's
  ``[programme] robot`` says;
- the caregiver keeps its parameters and forgets part of what it learned: every learned value
  decays towards the model's starting value, keeping ``0.5 ** (days / half_life_days)``
  (``BatchCaregiver.forget``, each model's own memory; docs/model.md), over the days since the
  participant's last session: ``every_days`` for one who comes on the due day, more after a late
  or missed session (``Attendance``: who misses a session, and how late the others come);
- a missed session has no trials: the robot and the caregiver come to the next one as they left
  the last one done, as in a live programme, whose memory is the fold of the logs of the sessions done;
- a persistent robot grows by the programme's progression rules after each session done, as a live
  one does (``session.programme.memories_after``: the same rule and the same new words); the robots of
  a session are then run in cohorts of one vocabulary size (``Cohort``), each participant keeping its
  row of the one caregiver, whose tables have room for every word the robot may come to know;
- a fresh robot with a vocabulary drawn per session says new words, so nothing the caregiver
  knew of the old ones carries over;
- a later session of a persistent robot opens with the study's retention probes: the caregiver
  chooses for the robot's best word of each probed need, and is told nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from babblelab.caregivers.base import FORGET_COUNTER
from babblelab.caregivers.builtin import BUILTIN
from babblelab.errors import UserError
from babblelab.mind import rng
from babblelab.mind.phonology import Vocabularies
from babblelab.session.engine import Robot, RobotMemory
from babblelab.session.probes import need_order
from babblelab.session.programme import memories_after
from babblelab.simulate.batch import BatchResult, run_trials

if TYPE_CHECKING:
    from babblelab.study.config import Study

DEFAULT_HALF_LIFE_DAYS = 7.0


@dataclass(frozen=True)
class Forgetting:
    """How much a caregiver keeps between sessions: exponential decay with a half-life in days."""

    half_life_days: float = DEFAULT_HALF_LIFE_DAYS  # math.inf: nothing is forgotten

    def __post_init__(self):
        if not self.half_life_days > 0:
            raise UserError(f"the forgetting half-life must be a positive number of days (or inf), "
                            f"got {self.half_life_days}")

    def retained(self, days: float) -> float:
        return 1.0 if math.isinf(self.half_life_days) else 0.5 ** (days / self.half_life_days)


MISSED = -1  # the day of a session a participant missed


@dataclass(frozen=True)
class Attendance:
    """How simulated participants keep to the plan (``study.schedule``'s rules): each later session
    (2 and on; session 1 starts the programme, so it is never late or missed) is missed with chance
    ``miss``; one that is done is late with chance ``late``, on a day drawn uniformly from the
    ``window_days`` days after its due day. The defaults: everyone comes on the due day."""

    miss: float = 0.0
    late: float = 0.0

    def check(self, programme) -> None:
        if self.late > 0 and programme.window_days == 0:
            raise UserError("--late-probability: this programme's window_days is 0, so a session cannot be "
                            "done late (it is missed the day after its due day)")

    def as_dict(self) -> dict:
        return {"miss_probability": self.miss, "late_probability": self.late}


# A session's adherence draws are the caregiver's (coming is the participant's doing), at a counter
# no trial, probe or forgetting uses (those count iterations, iterations past the last, and
# FORGET_COUNTER); their lanes: whether it is missed, whether late, and which day of the window.
ADHERENCE_COUNTER = FORGET_COUNTER + 1
_MISS, _LATE, _DAY = range(3)


def session_days(programme, seed: int, participants, attendance: Attendance) -> np.ndarray:
    """(participants, sessions): the day each participant did each session, counted from their first
    (day 0), or MISSED. Drawn per session id, so a participant's days do not depend on the batch."""
    ids = programme_session_ids(participants, programme.sessions)
    days = np.empty((len(ids[0]), programme.sessions), dtype=np.int64)
    days[:, 0] = 0
    for k in range(1, programme.sessions):
        u = rng.uniform(seed, ids[k][:, None], ADHERENCE_COUNTER, "caregiver", np.arange(3)[None, :])
        late = u[:, _LATE] < attendance.late
        delay = np.where(late, 1 + np.minimum(np.floor(u[:, _DAY] * programme.window_days).astype(np.int64),
                                              programme.window_days - 1), 0)
        days[:, k] = np.where(u[:, _MISS] < attendance.miss, MISSED, k * programme.every_days + delay)
    return days


def retained_over(forgetting: Forgetting, gaps: np.ndarray, attending: np.ndarray) -> float | np.ndarray:
    """What each participant keeps coming to a session ``gaps`` days after their last one (1 for one who
    does not come: they forget at their next session, over the whole gap); one float when all keep the same."""
    kept = np.ones(len(gaps))
    for gap in np.unique(gaps[attending]):  # a few distinct gaps: one share each
        kept[attending & (gaps == gap)] = forgetting.retained(int(gap))
    return float(kept[0]) if len(kept) and (kept == kept[0]).all() else kept


@dataclass(frozen=True)
class ProbeAnswers:
    """One session's retention probes, (participants, probes) each: the need asked, the word the
    robot said (an index into its vocabulary), the object the caregiver gave, and whether it was right."""

    needs: np.ndarray
    words: np.ndarray
    objects: np.ndarray
    correct: np.ndarray


@dataclass
class ProgrammeBatch:
    """Every session of a batch of participants: ``sessions[k − 1]`` is session k of each of them."""

    sessions: list[BatchResult]
    probes: list[ProbeAnswers | None]  # per session; None where it opened without probes
    # per session, the digest of the memory each participant's robot started from (its log's
    # robot_memory, as a live session records it); None for a robot that started afresh, and for
    # every session when the batch was run without keeping them
    memories: list[list[str] | None]
    days: np.ndarray  # (participants, sessions): the day each session was done, from the first; MISSED
    due: np.ndarray  # (sessions,): each session's due day, from the first
    # (participants, sessions): how many words each robot knew in each session (the same for all
    # without progression rules); for a missed session, those it would have had
    words: np.ndarray

    def attended(self, k: int) -> np.ndarray:
        """Per participant, whether they did session ``k`` (from 1)."""
        return self.days[:, k - 1] != MISSED


def programme_session_ids(participants: np.ndarray, sessions: int) -> list[np.ndarray]:
    """Ids of session 1, 2, … of each participant: ``p·K + k − 1``, distinct for every (p, k)."""
    participants = np.asarray(participants, dtype=np.int64)
    return [participants * sessions + k for k in range(sessions)]


def run_programme_batch(study: Study, condition: str, caregiver, seed: int, participants, forgetting: Forgetting,
                        perception: str | None = None, memories: bool = False,
                        attendance: Attendance = Attendance()) -> ProgrammeBatch:
    """Run every session of the programme for ``participants`` (their ids), in order; with
    ``memories``, keep the digest of what each later session's robot started from (for its log)."""
    programme = study.programme
    attendance.check(programme)
    ids = programme_session_ids(participants, programme.sessions)
    days = session_days(programme, seed, participants, attendance)
    last = days[:, 0].copy()  # each participant's last day with a session
    robot = Robot(study, condition, seed, ids[0], perception)
    caregiver.reset(study, seed, robot.sessions, caregiver_words(study, robot, caregiver))
    cohorts = [Cohort(None, robot)]
    sessions = [run_trials(robot, caregiver)]
    probes: list[ProbeAnswers | None] = [None]
    digests: list[list[str] | None] = [None]
    words = [vocabulary_sizes(cohorts, len(ids[0]))]
    persistent = programme.robot == "persistent"
    same_words = persistent or bool(study.vocabulary.words) or study.vocabulary.seed is not None
    for k in range(1, programme.sessions):
        cohorts, started = next_cohorts(study, condition, seed, ids[k - 1: k + 1], perception, cohorts,
                                        (sessions[-1], days[:, k - 1] != MISSED), memories)
        digests.append(started)
        words.append(vocabulary_sizes(cohorts, len(ids[k])))
        caregiver.next_session(ids[k])
        attending = days[:, k] != MISSED
        caregiver.forget(retained_over(forgetting, days[:, k] - last, attending) if same_words else 0.0)
        answers, result = run_cohorts(cohorts, caregiver, attending, persistent and programme.retention_trials > 0)
        probes.append(answers)
        sessions.append(result)
        last = np.where(attending, days[:, k], last)
    due = np.arange(programme.sessions) * programme.every_days
    return ProgrammeBatch(sessions, probes, digests, days, due, np.stack(words, axis=1))


def run_cohorts(cohorts: list[Cohort], caregiver, attending: np.ndarray,
                probing: bool) -> tuple[ProbeAnswers | None, BatchResult]:
    """A later session of every participant, each cohort as its own batch (a participant is in one
    cohort, and every draw is keyed by its own session, so their order does not matter): its retention
    probes, if ``probing``, then the trials of those ``attending``."""
    answers, results = [], []
    for cohort in cohorts:
        seen_by = cohort.caregiver(caregiver)
        if probing:
            answers.append(retention_probes(cohort.robot, seen_by))
        coming = cohort.of(attending)
        results.append(run_trials(cohort.robot, seen_by, attending=None if coming.all() else coming))
    participants = len(attending)
    return (merged_probes(cohorts, answers, participants) if probing else None,
            merged_results(cohorts, results, participants))


@dataclass(frozen=True)
class Cohort:
    """The participants of a session whose robots have one vocabulary size, run as a batch of their
    own (the engine's tables have one width): their rows in the programme's batch (None: every
    participant, in order) and their robots."""

    rows: np.ndarray | None
    robot: Robot

    def members(self, participants: int) -> list[int]:
        """The cohort's participants' rows, in the order of its batch."""
        return list(range(participants)) if self.rows is None else self.rows.tolist()

    def of(self, values: np.ndarray) -> np.ndarray:
        """The cohort's entries of a per-participant array."""
        return values if self.rows is None else values[self.rows]

    def caregiver(self, caregiver):
        """The participants' caregiver as the cohort's batch sees it (row i: the cohort's i-th participant)."""
        return caregiver if self.rows is None else CaregiverRows(caregiver, self.rows)


class CaregiverRows:
    """A caregiver of the whole batch seen through some of its rows: row i here is row ``rows[i]``
    there. Each participant keeps one caregiver (its parameters, memory and draws, all keyed by its
    own row and session) whatever cohort its robot is in."""

    def __init__(self, caregiver, rows: np.ndarray):
        self.caregiver, self.rows = caregiver, rows

    @property
    def name(self) -> str:
        return self.caregiver.name

    def draw(self, rows, iteration, word, need):
        return self.caregiver.draw(self.rows[rows], iteration, word, need)

    def observe(self, rows, iteration, word, objects, reward, expression) -> None:
        self.caregiver.observe(self.rows[rows], iteration, word, objects, reward, expression)


def caregiver_words(study: Study, robot: Robot, caregiver):
    """The vocabularies the caregiver is reset with. Under progression its tables, which have a
    column per word, have room from the start for every word the robot may come to know (a word not
    said yet is as never heard, and only a said word's column is read, so the room changes no
    choice); the built-in models read only how many words there are."""
    rules = study.programme.progression
    if not rules:
        return robot.vocabulary
    if type(caregiver) not in BUILTIN.values():
        raise UserError(f"caregiver {caregiver.name} cannot be simulated over a programme with "
                        "[[programme.progression]] rules: only the built-in models have room for the words the robot "
                        "adds between sessions")
    most = len(robot.vocabulary[0]) + (study.programme.sessions - 1) * sum(rule.add_words for rule in rules)
    return Vocabularies.repeated(("",) * most, len(robot.sessions))


def next_cohorts(study: Study, condition: str, seed: int, ids: list[np.ndarray], perception: str | None,
                 cohorts: list[Cohort], previous: tuple[BatchResult, np.ndarray],
                 memories: bool) -> tuple[list[Cohort], list[str] | None]:
    """The robots of the participants' next session (``ids``: the last session's ids and the next's)
    and, with ``memories``, the digest of what each persistent one starts from. A persistent robot
    starts from what it knew at the end of its last session (``previous``: that session's result, and
    who did it), grown by the progression rules as a live one is (``session.programme.memories_after``);
    a missed session grows nothing."""
    if study.programme.robot != "persistent":
        return [Cohort(None, Robot(study, condition, seed, ids[1], perception))], None
    if not study.programme.progression:
        (last,) = cohorts
        robot = Robot(study, condition, seed, ids[1], perception)
        robot.continue_from(last.robot)
        return [Cohort(None, robot)], [last.robot.memory(row).digest() for row in range(len(ids[1]))] if memories else None
    known = grown_memories(study, seed, ids[0], cohorts, previous)
    sizes = np.array([len(memory.vocabulary) for memory in known])
    groups = [np.flatnonzero(sizes == size) for size in np.unique(sizes)]
    next_ = [Cohort(rows if len(groups) > 1 else None,
                    Robot(study, condition, seed, ids[1][rows], perception, memory=[known[i] for i in rows]))
             for rows in groups]
    return next_, [memory.digest() for memory in known] if memories else None


def grown_memories(study: Study, seed: int, last_ids: np.ndarray, cohorts: list[Cohort],
                   previous: tuple[BatchResult, np.ndarray]) -> list[RobotMemory]:
    """Per participant, what their robot knows after their last session: its robot's memory, grown
    by the progression rules after a session they did (converged as the batch's own end reason says)."""
    result, done = previous
    held = [(row, cohort.robot.memory(j)) for cohort in cohorts for j, row in enumerate(cohort.members(len(last_ids)))]
    known = [memory for _, memory in sorted(held, key=lambda pair: pair[0])]
    rows = np.flatnonzero(done).tolist()
    reasons = result.end_reasons
    grown = memories_after([known[i] for i in rows], study.programme.progression,
                           [reasons[i] == "converged" for i in rows], seed, last_ids[rows].tolist(),
                           cohorts[0].robot.policy.initial_q)
    for i, memory in zip(rows, grown):
        known[i] = memory
    return known


def vocabulary_sizes(cohorts: list[Cohort], participants: int) -> np.ndarray:
    """Per participant, how many words their robot knows in the session the cohorts run."""
    sizes = np.empty(participants, dtype=np.int64)
    for cohort in cohorts:
        sizes[slice(None) if cohort.rows is None else cohort.rows] = len(cohort.robot.vocabulary[0])
    return sizes


def merged_results(cohorts: list[Cohort], results: list[BatchResult], participants: int) -> BatchResult:
    """The cohorts' results as one batch's, each participant in its row."""
    if cohorts[0].rows is None:
        return results[0]
    vocabulary: list[tuple[str, ...]] = [()] * participants
    for cohort, result in zip(cohorts, results):
        for j, row in enumerate(cohort.members(participants)):
            vocabulary[row] = result.vocabulary[j]
    recorded = results[0].levels is not None
    return replace(results[0], sessions=_by_row(cohorts, [r.sessions for r in results], participants, 0),
                   vocabulary=vocabulary,
                   trials={name: _by_row(cohorts, [r.trials[name] for r in results], participants, 1)
                           for name in results[0].trials},
                   levels=_by_row(cohorts, [r.levels for r in results], participants, 1) if recorded else None,
                   motivation=_by_row(cohorts, [r.motivation for r in results], participants, 1) if recorded else None)


def merged_probes(cohorts: list[Cohort], answers: list[ProbeAnswers], participants: int) -> ProbeAnswers:
    if cohorts[0].rows is None:
        return answers[0]
    return ProbeAnswers(*(_by_row(cohorts, [getattr(a, name) for a in answers], participants, 0)
                          for name in ("needs", "words", "objects", "correct")))


def _by_row(cohorts: list[Cohort], tables: list, participants: int, axis: int) -> np.ndarray:
    """The cohorts' tables as one, the participants on ``axis``, each in its row."""
    first = tables[0]
    shape = (*first.shape[:axis], participants, *first.shape[axis + 1:])
    merged = np.empty(shape, dtype=first.dtype)
    for cohort, table in zip(cohorts, tables):
        index = (slice(None),) * axis + (cohort.rows,)
        merged[index] = table
    return merged


def retention_probes(robot: Robot, caregiver) -> ProbeAnswers:
    """The caregiver's answers to the session's probes (before its first trial).

    As in a live session: each probe asks a need (``session.probes.need_order``) with the word
    the robot values most for it, and nothing follows, so neither side learns."""
    study = robot.study
    count, rows = study.programme.retention_trials, np.arange(len(robot.sessions))
    needs = np.array([need_order(len(study.needs), count, robot.seed, int(session)) for session in robot.sessions])
    affordance = np.asarray(study.affordances())
    words, objects = np.zeros_like(needs), np.zeros_like(needs)
    for j in range(count):
        need = needs[:, j]
        words[:, j] = np.argmax(robot.values.q[rows, need], axis=1)  # the first of equals, as best_word
        # Counters past every trial's iteration: a probe's draw never coincides with a choice's.
        counter = np.full(len(rows), study.end.max_iterations + 1 + j)
        objects[:, j], _ = caregiver.draw(rows, counter, words[:, j], need)
    return ProbeAnswers(needs, words, objects, affordance[objects] == needs)


def early_accuracy(result: BatchResult) -> np.ndarray:
    """Per session, the share rewarded among its first m trials (m: the MAR window): what is left of
    the last session's learning shows first here."""
    window = result.study.end.window
    rewards = result.trials["reward"][:window]
    happened = rewards != 0
    return (rewards > 0).sum(axis=0) / np.maximum(happened.sum(axis=0), 1)


SESSION_OUTCOMES = ("early_accuracy", "human_accuracy", "terminal_accuracy", "mean_reward")


def session_outcomes(batch: ProgrammeBatch, k: int) -> dict[str, np.ndarray]:
    """Per participant, the outcomes of session ``k`` (from 1) and its retention accuracy (NaN without
    probes); NaN for every outcome of a participant who missed it."""
    result = batch.sessions[k - 1]
    probes = batch.probes[k - 1]
    n = len(result.sessions)
    attended = batch.attended(k)
    with np.errstate(invalid="ignore", divide="ignore"):  # a missed session has no trials to divide by
        metrics = result.metrics
        outcomes = {"early_accuracy": early_accuracy(result), "human_accuracy": metrics["human_accuracy"],
                    "terminal_accuracy": metrics["terminal_accuracy"], "mean_reward": metrics["mean_reward"],
                    "converged": metrics["converged"].astype(float),
                    "retention_accuracy": probes.correct.mean(axis=1) if probes is not None else np.full(n, np.nan)}
    if attended.all():
        return outcomes
    return {name: np.where(attended, values, np.nan) for name, values in outcomes.items()}


def session_adherence(batch: ProgrammeBatch, k: int) -> dict[str, int]:
    """How many participants did session ``k`` (from 1), how many of them late, and how many missed it."""
    days = batch.days[:, k - 1]
    done = days != MISSED
    return {"done": int(done.sum()), "late": int((done & (days > batch.due[k - 1])).sum()),
            "missed": int((~done).sum())}


def adherence_summary(batch: ProgrammeBatch) -> dict:
    """Adherence over the whole programme, as ``babblelab programme adherence`` counts a live one's:
    sessions done (of which late) and missed, and done / (done + missed)."""
    counts = [session_adherence(batch, k) for k in range(1, len(batch.sessions) + 1)]
    done, late, missed = (sum(c[key] for c in counts) for key in ("done", "late", "missed"))
    return {"done": done, "late": late, "missed": missed, "rate": done / (done + missed)}


def by_session(batch: ProgrammeBatch) -> list[dict]:
    """One row per programme session: its adherence, and the mean of each outcome over the
    participants who did it (censored kept), and the mean MAR curve of those sessions."""
    from babblelab.simulate.run import mean_mar_by_iteration

    rows = []
    for k in range(1, len(batch.sessions) + 1):
        outcomes = session_outcomes(batch, k)
        adherence = session_adherence(batch, k)
        row: dict = {"session": k, "participants": adherence["done"], **adherence}
        for name, values in outcomes.items():
            row[name] = float(np.nanmean(values)) if np.isfinite(values).any() else None
        row["vocabulary_size"] = vocabulary_summary(batch.words[batch.attended(k), k - 1])
        # iteration, mean, SD and number running of the MAR of the sessions done (mar.png draws them)
        row["mar_by_iteration"] = mean_mar_by_iteration([batch.sessions[k - 1]]) if adherence["done"] else None
        rows.append(row)
    return rows


def vocabulary_summary(sizes: np.ndarray) -> dict | None:
    """How many words the robots of the sessions done knew: mean, least, most, and the share of
    the sessions at each size (None when nobody did the session)."""
    if not len(sizes):
        return None
    counts = np.bincount(sizes)
    return {"mean": float(sizes.mean()), "min": int(sizes.min()), "max": int(sizes.max()),
            "share": {str(size): float(counts[size] / len(sizes)) for size in np.flatnonzero(counts).tolist()}}


# --------------------------------------------------------------------------- simulate and power
def run_programme(study: Study, caregiver: str, conditions: list[str], participants: int, seed: int,
                  forgetting: Forgetting, perception: str | None = None, caregiver_params: dict | None = None,
                  population=None, memories: bool = False,
                  attendance: Attendance = Attendance()) -> dict[str, ProgrammeBatch]:
    """Each condition's ``participants`` through the whole programme (``run_programme_batch``)."""
    from babblelab.caregivers import load_caregiver

    batches = {}
    for k, condition in enumerate(conditions):
        ids = np.arange(k * participants, (k + 1) * participants)  # ids never repeat across conditions
        model = load_caregiver(caregiver, caregiver_params, population)
        batches[condition] = run_programme_batch(study, condition, model, seed, ids, forgetting, perception, memories,
                                                 attendance)
    return batches


def programme_report(study: Study, caregiver: str, seed: int, participants: int, forgetting: Forgetting,
                     batches: dict[str, ProgrammeBatch], attendance: Attendance = Attendance()) -> dict:
    """The SIMULATED means by session of each condition's batch, and each condition's adherence."""
    return {"simulated": True, "study": study.slug, "caregiver": caregiver, "seed": seed,
            "participants_per_condition": participants,
            "programme": programme_inputs(study, forgetting, attendance),
            "conditions": {condition: by_session(batch) for condition, batch in batches.items()},
            "adherence": {condition: adherence_summary(batch) for condition, batch in batches.items()}}


def programme_inputs(study: Study, forgetting: Forgetting, attendance: Attendance) -> dict:
    programme = study.programme
    half_life = forgetting.half_life_days
    return {"sessions": programme.sessions, "every_days": programme.every_days,
            "window_days": programme.window_days, "robot": programme.robot,
            "retention_trials": programme.retention_trials,
            "progression": [rule.model_dump(mode="json") for rule in programme.progression],
            "half_life_days": None if math.isinf(half_life) else half_life,
            "retained_between_sessions": forgetting.retained(programme.every_days), **attendance.as_dict()}
