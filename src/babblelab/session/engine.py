"""The robot of a batch of sessions: one trial loop, shared by the simulator and the server.

A batch holds the state of S robots as arrays whose first axis is the session. The live
server drives a batch of one; the simulator drives thousands in lockstep. Both call
``prompt`` (the robot expresses a need and babbles) and ``receive`` (the caregiver's object
arrives; the robot learns and reacts), so there is one implementation of every rule.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from numpy.typing import ArrayLike

from babblelab import kernels
from babblelab.memory import BlockPool, Layout, zeroed_tables
from babblelab.mind import feedback, motivation, rng, words
from babblelab.mind.perception import make_perceiver
from babblelab.mind.perception.symbolic import SymbolicPerceiver
from babblelab.mind.phonology import Vocabularies, vocabularies
from babblelab.mind.rowwise import WIDE, row_min
from babblelab.session.metrics import mar_at

if TYPE_CHECKING:
    from babblelab.mind.perception.sift import SiftPerceiver
    from babblelab.study.config import PolicySpec, RewardSpec, Study

END_REASONS = ("", "converged", "needs_fulfilled", "max_iterations", "abandoned")
# The types a trial's fields are written in where they are kept (the simulator's record): small
# integers hold every value the engine gives, and are cheap to write and to hold.
PROMPT_TYPES = {"iteration": np.int32, "need": np.int8, "ticks": np.int32, "word": np.int8, "p_word": np.float64,
                "word_known": np.int8}
REACTION_TYPES = {"reward": np.int8, "expression": np.int8, "satisfied_need": np.int8, "predicted_need": np.int8,
                  "mar": np.float64, "end_reason": np.int8}
_STATE_MEMORY = BlockPool()
_NO_KNOWN = np.zeros(0, dtype=PROMPT_TYPES["word_known"])  # the compiled prompt wrote word_known itself
_NO_TABLE = np.zeros(0, dtype=np.int64)  # non-DOT: the compiled rules draw the expression instead


@dataclass(frozen=True)
class Prompt:
    """What the robot does at the start of a trial, one entry per row."""

    iteration: np.ndarray
    need: np.ndarray
    ticks: np.ndarray
    levels: np.ndarray
    motivation: np.ndarray
    word: np.ndarray
    p_word: np.ndarray
    word_known: np.ndarray


@dataclass(frozen=True)
class Reaction:
    """What follows the caregiver's object, one entry per row."""

    iteration: np.ndarray
    reward: np.ndarray
    expression: np.ndarray
    satisfied_need: np.ndarray
    predicted_need: np.ndarray
    mar: np.ndarray
    end_reason: np.ndarray  # index into END_REASONS; 0 while the session goes on


@dataclass(frozen=True)
class RobotMemory:
    """What one robot has learned and keeps into a programme's next session: its words and their
    values, and its perception. Always derived from a replayed log, never stored."""

    vocabulary: tuple[str, ...]
    q: np.ndarray  # (needs, words)
    pulls: np.ndarray
    wins: np.ndarray
    perception: dict[str, np.ndarray] | None  # a learning perceiver's state; None for a symbolic one

    def digest(self) -> str:
        digest = hashlib.sha256(repr(self.vocabulary).encode())
        for part in (self.q, self.pulls, self.wins, *(self.perception or {}).values()):
            digest.update(str(np.shape(part)).encode())
            digest.update(np.ascontiguousarray(part).tobytes())
        return digest.hexdigest()[:32]

    def with_words(self, new_words: tuple[str, ...], initial_q: float) -> RobotMemory:
        """The same memory with ``new_words`` added; the robot knows nothing of them yet."""
        extra = (self.q.shape[0], len(new_words))
        return RobotMemory(self.vocabulary + tuple(new_words),
                           np.concatenate([self.q, np.full(extra, float(initial_q))], axis=1),
                           np.concatenate([self.pulls, np.zeros(extra, np.int64)], axis=1),
                           np.concatenate([self.wins, np.zeros(extra, np.int64)], axis=1), self.perception)


def _policy(spec: PolicySpec, reward: RewardSpec) -> words.Policy:
    return words.Policy(spec.name, spec.alpha, spec.epsilon, spec.temperature, spec.ucb_c, spec.ties,
                        spec.initial_q, reward.success, reward.failure)


class Robot:
    """S robots of one study condition, seeded by (seed, session id)."""

    def __init__(self, study: Study, condition: str, seed: int, session_ids: ArrayLike, perception: str | None = None,
                 memory: RobotMemory | Sequence[RobotMemory] | None = None):
        self.study = study
        self.condition = study.condition(condition)
        self.seed = int(seed)
        self.sessions = np.asarray(session_ids, dtype=np.int64).reshape(-1)
        self.policy = _policy(study.policy_for(condition), study.reward)
        self.reward_from_perception = study.reward.from_ == "perception"
        self.perception = perception or study.perception.kind
        n, needs = len(self.sessions), len(study.needs)
        self.vocabulary: Sequence[tuple[str, ...]] = self._draw_vocabulary() if memory is None else (
            Vocabularies.repeated(memory.vocabulary, n) if isinstance(memory, RobotMemory)
            else _row_vocabularies(memory, n))
        self.decay = np.asarray([study.motivation.decay[need] for need in study.needs])
        self.affordance = np.asarray(study.affordances(), dtype=np.int64)
        self.positive_expression = feedback.positive_table(self.condition.feedback, study.needs, study.feedback.dot,
                                                           study.feedback.common)
        m = study.motivation
        state = zeroed_tables(_STATE_MEMORY, self._state_layout(n, needs, len(self.vocabulary[0])))
        self.levels = state["levels"]
        self.levels[:] = motivation.initial_levels(self.seed, self.sessions, needs, m.initial_low, m.initial_high)
        self.clock = state["clock"]
        state["q"][:] = self.policy.initial_q
        self.values = words.WordValues(state["q"], state["pulls"], state["wins"])
        self.iteration = state["iteration"]
        self.reward_sums = state["reward_sums"]
        self.fulfilled = state["fulfilled"]
        self.end_reason = state["end_reason"]
        self.pending_need, self.pending_word = state["pending_need"], state["pending_word"]
        self.pending_need[:] = self.pending_word[:] = -1
        self.perceiver = make_perceiver(self.perception, study, self.sessions, self.seed)
        self.streams = rng.Streams(self.seed, self.sessions)
        if memory is not None:
            self._remember(memory)

    def _state_layout(self, n: int, needs: int, vocabulary: int) -> Layout:
        """The robots' per-session tables, kept together (``memory.zeroed_tables``)."""
        by_word, count = (n, needs, vocabulary), np.dtype(np.int64)
        return {"levels": ((n, needs), np.dtype(np.float64)), "clock": ((n,), count), "q": (by_word, np.dtype(np.float64)),
                "pulls": (by_word, count), "wins": (by_word, count), "iteration": ((n,), count),
                # Trial by trial, then session: a batch's sessions are all at the same trial, so one step
                # reads and writes one stretch of memory rather than a cache line per session.
                "reward_sums": ((self.study.end.max_iterations + 1, n), np.dtype(np.float64)),
                "fulfilled": ((n, needs), count), "end_reason": ((n,), count), "pending_need": ((n,), count),
                "pending_word": ((n,), count)}

    def _remember(self, memory: RobotMemory | Sequence[RobotMemory]) -> None:
        """Start every row from ``memory`` (a programme's persistent robot), or each row from its own
        (a batch of programme participants whose vocabularies have grown differently)."""
        if not isinstance(memory, RobotMemory):
            states = [m.perception for m in memory if m.perception is not None]  # all or none: one perceiver
            perception = {key: np.stack([state[key] for state in states]) for key in states[0]} if states else None
            self._start_from(np.stack([m.q for m in memory]), np.stack([m.pulls for m in memory]),
                             np.stack([m.wins for m in memory]), perception)
            return
        n = len(self.sessions)
        perception = None if memory.perception is None else {
            key: np.repeat(value[None], n, axis=0) for key, value in memory.perception.items()}
        self._start_from(memory.q, memory.pulls, memory.wins, perception)

    def continue_from(self, previous: Robot) -> None:
        """Start every row from what the same row of ``previous`` had learned: a batch of programme
        participants, each robot in its next session (``_remember`` for one robot in many rows)."""
        self.vocabulary = previous.vocabulary
        state = getattr(previous.perceiver, "state", None)
        self._start_from(previous.values.q, previous.values.pulls, previous.values.wins,
                         state() if state is not None else None)

    def _start_from(self, q: np.ndarray, pulls: np.ndarray, wins: np.ndarray,
                    perception: dict[str, np.ndarray] | None) -> None:
        self.values.q[:] = q
        self.values.pulls[:] = pulls
        self.values.wins[:] = wins
        if perception is not None:
            learner = cast("SiftPerceiver", self.perceiver)  # only a learning perceiver has a state to carry
            learner.load_state(perception)

    def memory(self, row: int = 0) -> RobotMemory:
        """What row ``row``'s robot has learned, to carry into a programme's next session."""
        state = getattr(self.perceiver, "state", None)
        perception = {key: value[row].copy() for key, value in state().items()} if state is not None else None
        return RobotMemory(tuple(self.vocabulary[row]), self.values.q[row].copy(), self.values.pulls[row].copy(),
                           self.values.wins[row].copy(), perception)

    def _draw_vocabulary(self) -> Vocabularies:
        spec = self.study.vocabulary
        if spec.words:
            return Vocabularies.repeated(tuple(spec.words), len(self.sessions))
        if spec.seed is not None:
            return Vocabularies.repeated(vocabularies(spec.size, spec.seed, [0])[0], len(self.sessions))
        return vocabularies(spec.size, self.seed, self.sessions)

    @property
    def ended(self) -> np.ndarray:
        return self.end_reason > 0

    # One trial ---------------------------------------------------------------------------
    def _select(self, rows: np.ndarray) -> np.ndarray | slice:
        """``rows`` for plain gathers, or a slice while every session is in the step (no copy)."""
        return slice(None) if len(rows) == len(self.sessions) else rows

    def prompt(self, rows: np.ndarray, into: dict[str, np.ndarray] | None = None) -> Prompt:
        """Ticks pass until a need is strong enough; the robot expresses it and babbles. When ``into``
        is given (the simulator's record of this trial: levels and motivation (rows, needs), and each
        field of ``PROMPT_TYPES``), the rows' values are written there too, by the compiled rule at once;
        the compiled rules then fill word_known in ``receive``, which reads the same table to learn
        (so ``into``'s word_known is complete once the trial's ``receive`` has run)."""
        if self._prompt_compiles(rows):
            return self._prompt_compiled(rows, into)
        at = self._select(rows)
        n = self.iteration[at] + 1
        stimulus = self.perceiver.stimulus()[at]
        ticks, levels, m = self._wait_for_need(at, rows, stimulus)
        self.levels[at] = levels
        self.clock[at] += ticks
        need = motivation.strongest_need(m, lambda tied: self.streams.uniform("need_tie", rows[tied], n[tied]))
        word, p_word = words.choose(self.policy, self.values, rows, need, self.streams, n)
        known = self.values.wins.reshape(-1)[self.values.flat_index(rows, need, word)] > 0
        self.pending_need[at] = need
        self.pending_word[at] = word
        prompted = Prompt(n, need, ticks, levels, m, word, p_word, known)
        if into is not None:
            _write_into(into, prompted, ("levels", "motivation", *PROMPT_TYPES))
        return prompted

    def _prompt_compiles(self, rows: np.ndarray) -> bool:
        """Whether every rule of ``prompt`` has a compiled row step for this set-up."""
        policy = self.policy
        return (kernels.on(len(rows)) and self.study.motivation.noise == 0.0 and policy.name in ("epsilon_greedy", "greedy")
                and policy.ties == "uniform" and self.values.q.shape[2] <= WIDE)

    def _prompt_compiled(self, rows: np.ndarray, into: dict[str, np.ndarray] | None) -> Prompt:
        from babblelab.session.kernels import prompt

        spec = self.study.motivation
        epsilon = self.policy.epsilon if self.policy.name == "epsilon_greedy" else 0.0
        out = into if into is not None else _outputs(len(rows), {"levels": len(self.decay), "motivation": len(self.decay)},
                                                     PROMPT_TYPES)
        n, need, word = prompt(
            rows, self.iteration, self.levels, self.clock, self.perceiver.stimulus(), self.decay, float(spec.threshold),
            int(spec.max_ticks), self.streams.keys("need_tie"), self.values.q, self.values.wins, float(epsilon),
            self.streams.keys("policy"), self.pending_need, self.pending_word, out["levels"], out["motivation"],
            out["iteration"], out["need"], out["ticks"], out["word"], out["p_word"], out["word_known"],
            into is not None and self._receive_compiles(rows))
        return Prompt(n, need, out["ticks"], out["levels"], out["motivation"], word, out["p_word"], out["word_known"])

    def _wait_for_need(self, at: np.ndarray | slice, rows: np.ndarray,
                       stimulus: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        spec = self.study.motivation
        levels = self.levels[at]
        if spec.noise == 0.0:
            return motivation.wait_for_need(levels, stimulus, self.decay, spec.threshold, spec.max_ticks)
        ticks, levels = motivation.noisy_ticks(levels, stimulus, self.decay, spec.threshold, spec.noise,
                                               spec.max_ticks, self.seed, self.sessions[rows], self.clock[at])
        return ticks, levels, motivation.motivation(levels, stimulus)

    def receive(self, rows: np.ndarray, objects: np.ndarray, views: Sequence[np.ndarray | None] | None = None,
                into: dict[str, np.ndarray] | None = None) -> Reaction:
        """The caregiver gave ``objects``: perceive, consume, learn, react, maybe end. When ``into`` is
        given (the simulator's record of this trial), each field of ``REACTION_TYPES`` is written there too."""
        if self._receive_compiles(rows):
            return self._receive_compiled(rows, objects, into)
        reaction = self._receive(rows, objects, views)
        if into is not None:
            _write_into(into, reaction, tuple(REACTION_TYPES))
        return reaction

    def _receive_compiles(self, rows: np.ndarray) -> bool:
        return kernels.on(len(rows)) and isinstance(self.perceiver, SymbolicPerceiver)

    def _receive(self, rows: np.ndarray, objects: np.ndarray, views: Sequence[np.ndarray | None] | None) -> Reaction:
        at = self._select(rows)
        need, word = self.pending_need[at].copy(), self.pending_word[at].copy()  # a view when at is a slice
        satisfied = self.affordance[objects]
        response = self._consume(rows, satisfied)
        predicted = self.perceiver.observe(rows, objects, views, response)
        judged = predicted if self.reward_from_perception else satisfied
        success = judged == need
        reward = np.where(success, 1, -1)
        words.update(self.policy, self.values, rows, need, word, success)
        n, mar, reason = self._settle_compiled(rows, need, reward) if kernels.on(len(rows)) else self._settle(rows, need, reward)
        expression = feedback.expressions(reward, need, self.positive_expression, self.streams, rows, n)
        self.end_reason[at] = reason
        return Reaction(n, reward, expression, satisfied, predicted, mar, reason)

    def _receive_compiled(self, rows: np.ndarray, objects: np.ndarray, into: dict[str, np.ndarray] | None) -> Reaction:
        from babblelab.session.kernels import receive

        policy, perceiver = self.policy, cast("SymbolicPerceiver", self.perceiver)
        table = _NO_TABLE if self.positive_expression is None else self.positive_expression
        out = into if into is not None else _outputs(len(rows), {}, REACTION_TYPES)
        n, reward, expression = receive(
            rows, objects, self.affordance, perceiver.affordance, self.reward_from_perception, self.levels,
            float(self.study.motivation.satiation), self.pending_need, self.pending_word, self.values.q,
            self.values.pulls, self.values.wins, float(policy.alpha), float(policy.success), float(policy.failure),
            self.iteration, self.fulfilled, self.reward_sums, self._end_rule_codes, table, self.streams.keys("feedback"),
            len(feedback.POSITIVE), self.end_reason, out["reward"], out["expression"], out["satisfied_need"],
            out["predicted_need"], out["mar"], out["end_reason"], _NO_KNOWN if into is None else into["word_known"])
        return Reaction(n, reward, expression, out["satisfied_need"], out["predicted_need"], out["mar"],
                        out["end_reason"])

    @cached_property
    def _end_rule_codes(self) -> np.ndarray:
        """The end rule as the compiled rules take it (``session.kernels.settle``)."""
        end = self.study.end
        return np.array([END_REASONS.index(end.rule), end.window, end.criterion, end.min_iterations,
                         end.fulfilled_times, end.max_iterations], dtype=float)

    def _settle(self, rows: np.ndarray, need: np.ndarray, reward: np.ndarray) -> tuple[np.ndarray, ...]:
        """Count the outcome and advance the iteration; returns (iteration, MAR, end reason) per row."""
        at = self._select(rows)
        n = self.iteration[at] + 1
        # Flat indices into the 2-D tables: cheaper than paired fancy indexing.
        self.fulfilled.reshape(-1)[rows * self.fulfilled.shape[1] + need] += reward > 0
        sums, width = self.reward_sums.reshape(-1), self.reward_sums.shape[1]
        sums[n * width + rows] = sums[(n - 1) * width + rows] + reward
        self.iteration[at] = n
        self.pending_need[at] = -1
        self.pending_word[at] = -1
        mar = mar_at(self.reward_sums, rows, n, self.study.end.window)
        return n, mar, self._end_reason(rows, n, mar)

    def _settle_compiled(self, rows: np.ndarray, need: np.ndarray, reward: np.ndarray) -> tuple[np.ndarray, ...]:
        from babblelab.session.kernels import settle

        return settle(rows, need, reward, self.iteration, self.fulfilled, self.reward_sums, self.pending_need,
                      self.pending_word, self._end_rule_codes)

    def _consume(self, rows: np.ndarray, satisfied: np.ndarray) -> np.ndarray | None:
        """The object is consumed whatever the need; returns RIS, the observed change of the
        homeostatic variables (capped at the ideal value), when perception learns from it."""
        if not self.perceiver.needs_views:
            motivation.consume_one(self.levels, rows, satisfied, self.study.motivation.satiation)
            return None
        before = self.levels[rows]
        motivation.consume_one(self.levels, rows, satisfied, self.study.motivation.satiation)
        return self.levels[rows] - before

    def _end_reason(self, rows: np.ndarray, n: np.ndarray, mar: np.ndarray) -> np.ndarray:
        end = self.study.end
        long_enough = n >= max(end.min_iterations, 1)
        if end.rule == "converged":
            done = long_enough & (n >= end.window) & (mar >= end.criterion)
            reason = np.where(done, END_REASONS.index("converged"), 0)
        elif end.rule == "needs_fulfilled":
            done = long_enough & (row_min(self.fulfilled[rows]) >= end.fulfilled_times)
            reason = np.where(done, END_REASONS.index("needs_fulfilled"), 0)
        else:
            reason = np.zeros(len(rows), dtype=np.int64)
        capped = (reason == 0) & (n >= end.max_iterations)
        return np.where(capped, END_REASONS.index("max_iterations"), reason)

    def abandon(self, rows: np.ndarray) -> None:
        self.end_reason[rows] = END_REASONS.index("abandoned")

    # Inspection ---------------------------------------------------------------------------
    def digest(self, row: int | None = None) -> str:
        """Hash of the whole learning state, to show two robots are identical."""
        pick = slice(None) if row is None else slice(row, row + 1)
        parts = [self.levels[pick], self.clock[pick], self.values.q[pick], self.values.pulls[pick],
                 self.values.wins[pick], self.iteration[pick], self.reward_sums.T[pick], self.fulfilled[pick],
                 self.end_reason[pick]]
        digest = hashlib.sha256()
        for part in parts:
            digest.update(np.ascontiguousarray(part).tobytes())
        digest.update(self.perceiver.state_digest().encode())
        return digest.hexdigest()

    def snapshot(self, row: int = 0) -> dict[str, Any]:
        """The robot's state in plain data, for the dashboard."""
        needs = self.study.needs
        return {
            "iteration": int(self.iteration[row]),
            "levels": dict(zip(needs, self.levels[row].tolist())),
            "vocabulary": list(self.vocabulary[row]),
            "q": {need: self.values.q[row, i].tolist() for i, need in enumerate(needs)},
            "fulfilled": dict(zip(needs, self.fulfilled[row].tolist())),
            "perception": self.perception,
            "policy": self.policy.name,
        }


def _row_vocabularies(memories: Sequence[RobotMemory], rows: int) -> list[tuple[str, ...]]:
    """Each row's words, from its own memory: one memory per row, all of one vocabulary size (the
    batch's tables have one width)."""
    if len(memories) != rows or len({len(m.vocabulary) for m in memories}) != 1:
        raise ValueError(f"one memory per row, all with as many words: got {len(memories)} for {rows} rows, "
                         f"with {sorted({len(m.vocabulary) for m in memories})} words")
    return [m.vocabulary for m in memories]


def _outputs(rows: int, tables: dict[str, int], fields: dict[str, Any]) -> dict[str, np.ndarray]:
    """Fresh outputs for a compiled rule: a (rows, width) table per ``tables`` entry, a row per field."""
    out = {name: np.empty((rows, width)) for name, width in tables.items()}
    out.update((name, np.empty(rows, dtype=dtype)) for name, dtype in fields.items())
    return out


def _write_into(into: dict[str, np.ndarray], trial: Prompt | Reaction, names: Sequence[str]) -> None:
    for name in names:
        into[name][...] = getattr(trial, name)
