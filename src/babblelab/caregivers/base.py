"""The caregiver protocol and the adapter that runs per-session plugins inside a batch.

A caregiver written by a user implements three methods, one session at a time:

    reset(rng, study)                              # a fresh participant
    choose(word, view) -> object id                 # which object to hand over
    observe(word, object, reward, expression)       # what happened

Built-in caregivers are written for a whole batch at once (``BatchCaregiver``) and run
vectorised; ``PerSessionCaregivers`` runs a user's class once per session, so a plugin gives
the same results alone as inside a batch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from babblelab.mind import rng
from babblelab.mind.feedback import EXPRESSIONS


@dataclass(frozen=True)
class View:
    """What a caregiver sees when the robot babbles.

    ``need`` is the ground truth, for upper-bound models such as ``oracle``; a model of a
    human must not read it (a human cannot see inside the robot).
    """

    iteration: int
    objects: tuple[str, ...]
    need: str


@runtime_checkable
class Caregiver(Protocol):
    def reset(self, rng: np.random.Generator, study) -> None: ...

    def choose(self, word: str, view: View) -> str: ...

    def observe(self, word: str, object: str, reward: int, expression: str) -> None: ...


class BatchCaregiver:
    """A caregiver model for a whole batch; rows index the batch's sessions."""

    name = "batch"
    batched = True

    def reset(self, study, seed: int, sessions: np.ndarray, vocabularies) -> None:
        self.study = study
        self.seed = int(seed)
        self.sessions = np.asarray(sessions, dtype=np.int64)
        self.n_objects = len(study.objects)
        self.n_words = len(vocabularies[0])
        self.streams = rng.Streams(self.seed, self.sessions)

    def _select(self, rows):
        """``rows`` for plain gathers, or a slice while every session is in the step (no copy)."""
        return slice(None) if len(rows) == len(self.sessions) else rows

    def _uniform(self, rows, iteration, lane=0) -> np.ndarray:
        return self.streams.uniform("caregiver", rows, iteration, lane)

    def choose(self, rows, iteration, word, need) -> np.ndarray:
        raise NotImplementedError

    def observe(self, rows, iteration, word, objects, reward, expression) -> None:
        """Default: a caregiver that does not learn."""


class PerSessionCaregivers(BatchCaregiver):
    """Runs one instance of a per-session caregiver class for every session of the batch."""

    def __init__(self, factory, label: str):
        self.factory = factory
        self.name = label

    def reset(self, study, seed, sessions, vocabularies) -> None:
        super().reset(study, seed, sessions, vocabularies)
        self.vocabularies = vocabularies
        self.object_ids = tuple(o.id for o in study.objects)
        self.instances = []
        for session in self.sessions:
            instance = self.factory()
            instance.reset(rng.generator(self.seed, int(session)), study)
            self.instances.append(instance)

    def choose(self, rows, iteration, word, need) -> np.ndarray:
        chosen = np.empty(len(rows), dtype=np.int64)
        for i, row in enumerate(rows):
            view = View(int(iteration[i]), self.object_ids, self.study.needs[int(need[i])])
            answer = self.instances[row].choose(self.vocabularies[row][int(word[i])], view)
            if answer not in self.object_ids:
                raise ValueError(f"caregiver {self.name} chose {answer!r}, not one of {', '.join(self.object_ids)}")
            chosen[i] = self.object_ids.index(answer)
        return chosen

    def observe(self, rows, iteration, word, objects, reward, expression) -> None:
        for i, row in enumerate(rows):
            self.instances[row].observe(self.vocabularies[row][int(word[i])], self.object_ids[int(objects[i])],
                                        int(reward[i]), EXPRESSIONS[int(expression[i])])
