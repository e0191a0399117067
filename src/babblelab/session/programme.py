"""A programme's persistent robot: session k+1 starts from the fold of the logs of sessions 1…k.

Nothing is copied between sessions. Each earlier session is replayed from its own log (and
verified, event by event), starting from what the one before it left; what the last one
left, grown by the programme's progression rules, is the next session's starting memory.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from babblelab.mind.phonology import vocabularies
from babblelab.session.engine import RobotMemory
from babblelab.session.session import Session

if TYPE_CHECKING:
    from babblelab.study.config import ProgressionRule


@dataclass(frozen=True)
class PastSession:
    """One earlier session of the participant, as stored: the config it ran and its log."""

    study: Any
    events: Sequence[Any]
    images: Mapping[str, bytes]


def memory_after(session: Session) -> RobotMemory:
    """What ``session``'s robot knows at its end, grown by the progression rules that apply."""
    return memories_after([session.robot.memory(0)], session.study.programme.progression,
                          [session.end_reason == "converged"], session.seed, [session.session_index],
                          session.robot.policy.initial_q)[0]


def memories_after(memories: Sequence[RobotMemory], progression: Sequence[ProgressionRule], converged: Sequence[bool],
                   seed: int, sessions: Sequence[int], initial_q: float) -> list[RobotMemory]:
    """What the robots of sessions ``sessions`` (ids under ``seed``, each done) know at their ends
    (``memories``; ``converged``: whether each converged), each grown by the progression rules
    that apply to it, in order: ``memory_after`` for one session or a simulated batch's. A rule's new
    words are drawn at once for the sessions whose vocabularies have one size."""
    grown = list(memories)
    for rule in progression:
        by_size: dict[int, list[int]] = defaultdict(list)
        for i in np.flatnonzero(grows(rule, converged)).tolist():
            by_size[len(grown[i].vocabulary)].append(i)
        for rows in by_size.values():
            added = new_words(seed, [sessions[i] for i in rows], [grown[i].vocabulary for i in rows], rule.add_words)
            for i, words in zip(rows, added):
                grown[i] = grown[i].with_words(words, initial_q)
    return grown


def grows(rule: ProgressionRule, converged: ArrayLike) -> NDArray[np.bool_]:
    """Whether progression ``rule`` adds words after a session that was done: after any, or only
    after one whose robot converged. ``converged`` is one flag, or one per session (the simulator's
    batch), and so is the answer."""
    return np.logical_or(rule.after == "any", converged)


def new_words(seed: int, sessions: Sequence[int], known: Sequence[tuple[str, ...]], count: int) -> list[tuple[str, ...]]:
    """For each of ``sessions`` (ids under ``seed``), ``count`` words its robot does not know
    (``known``: its vocabulary, all of one size), drawn from the session's own seed, so the log
    decides them: the first ``count`` of its ``len(known) + count`` drawn words that are new."""
    drawn = vocabularies(len(known[0]) + count, seed, sessions)
    return [_first_new(drawn[i], set(words), count) for i, words in enumerate(known)]


def _first_new(drawn: tuple[str, ...], known: set[str], count: int) -> tuple[str, ...]:
    return tuple(word for word in drawn if word not in known)[:count]


def replay_programme(past: Sequence[PastSession]) -> tuple[list[Session], RobotMemory | None]:
    """Replay the participant's earlier sessions in order, each from its predecessor's memory when
    its programme keeps the robot; (the replayed sessions, the memory the next session starts from)."""
    sessions: list[Session] = []
    memory = None
    for item in past:
        replayed = Session.replay(item.study, item.events, item.images, memory=memory)
        sessions.append(replayed)
        memory = memory_after(replayed) if item.study.programme.robot == "persistent" else None
    return sessions, memory
