"""One live session as an event-sourced state machine.

A session is its study config, its seed and an append-only list of events. The robot's
state is a deterministic fold over those events: ``Session.replay`` feeds the recorded
caregiver inputs back through the same trial loop and checks that every event the robot
derived comes out identical. That gives crash recovery, resume after a reload, and replay.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from babblelab.errors import UserError
from babblelab.session import events as ev
from babblelab.session.engine import END_REASONS, Robot, RobotMemory
from babblelab.session.events import Event
from babblelab.session.probes import Probe, probes_for

if TYPE_CHECKING:
    from babblelab.study.config import Study

ONE_ROW = np.zeros(1, dtype=np.int64)


class GiveError(UserError):
    """A give that cannot be applied; nothing in the session changed."""


class StaleIteration(GiveError):
    pass


class UnknownObject(GiveError):
    pass


class ImageRejected(GiveError):
    pass


class SessionOver(GiveError):
    pass


class NoProbePending(GiveError):
    pass


class ProbePending(GiveError):
    """A give while a retention probe waits: the probes come before the training trials."""


class QuestionnaireError(UserError):
    pass


class ReplayError(Exception):
    """Stored events that the robot does not reproduce: the log and the code disagree."""


@dataclass(frozen=True)
class Prompt:
    iteration: int
    word: str


@dataclass(frozen=True)
class ProbeAnswer:
    probe: int
    correct: bool
    next_probe: Probe | None
    next: Prompt | None  # the first training trial's prompt once the last probe is answered


@dataclass(frozen=True)
class Outcome:
    iteration: int
    reward: int
    expression: str
    sound: str
    next: Prompt | None
    ended: bool


def view_seeds(seed: int, sessions: ArrayLike, iteration: ArrayLike) -> np.ndarray:
    """Seeds of the simulated camera views of the objects given at ``iteration`` (arrays broadcast);
    the batch simulator and a lone session draw the same ones."""
    from babblelab.mind import rng

    return (rng.hash64(seed, sessions, iteration, "view") >> np.uint64(33)).astype(np.int64)


def rendered_view_seed(seed: int, session_index: int, iteration: int) -> int:
    return int(view_seeds(seed, session_index, iteration)[0])


class Session:
    def __init__(self, study: Study, condition: str, seed: int, session_index: int, perception: str | None = None,
                 memory: RobotMemory | None = None):
        self.study = study
        self.memory = memory
        self.robot = Robot(study, condition, seed, [session_index], perception, memory)
        self.seed = int(seed)
        self.session_index = int(session_index)
        self.events: list[Event] = []
        self.images: dict[str, bytes] = {}
        self.prompt: Prompt | None = None
        self.last_outcome: dict[str, Any] | None = None
        self.consented = False
        self.questionnaire: dict[str, Any] | None = None
        # A programme's later session (its robot continues) opens with retention probes.
        count = study.programme.retention_trials if memory is not None else 0
        self.probes = probes_for(study.needs, memory, count, seed, session_index) if memory and count else []
        self.probes_answered = 0

    # Lifecycle ----------------------------------------------------------------------------
    @classmethod
    def start(cls, study: Study, condition: str, seed: int, session_index: int = 0,
              perception: str | None = None, memory: RobotMemory | None = None) -> Session:
        """A new session; ``memory`` starts its robot from what an earlier session's had learned."""
        session = cls(study, condition, seed, session_index, perception, memory)
        session._begin()
        return session

    def _begin(self) -> None:
        robot = self.robot
        self._emit("session_started", ev.session_started(
            self.study, robot.condition, robot.policy.name, robot.perception, self.seed,
            self.session_index, robot.vocabulary[0], memory=self.memory))
        self._next_probe_or_prompt()

    def _next_probe_or_prompt(self) -> None:
        probe = self.probe
        if probe is None:
            self._next_prompt()
        else:
            self._emit("probe_prompted", ev.probe_prompted(probe.number, probe.of, probe.need, probe.word))

    @property
    def probe(self) -> Probe | None:
        """The retention probe waiting for the participant's object (None once they are all answered)."""
        if self.ended or self.probes_answered >= len(self.probes):
            return None
        return self.probes[self.probes_answered]

    def _emit(self, kind: str, data: dict[str, Any]) -> None:
        self.events.append(Event(len(self.events), kind, data))

    def _next_prompt(self) -> None:
        prompt = self.robot.prompt(ONE_ROW)
        self._emit("need_expressed", ev.need_expressed(self.study, prompt, 0))
        self._emit("babbled", ev.babbled(self.robot.vocabulary[0], prompt, 0))
        self.prompt = Prompt(int(prompt.iteration[0]), self.robot.vocabulary[0][int(prompt.word[0])])

    @property
    def ended(self) -> bool:
        return bool(self.robot.ended[0])

    @property
    def end_reason(self) -> str | None:
        return END_REASONS[int(self.robot.end_reason[0])] or None

    @property
    def condition(self) -> str:
        return self.robot.condition.name

    # Caregiver inputs -----------------------------------------------------------------------
    def give(self, object_id: str, iteration: int | None = None, image: bytes | None = None,
             reaction_time_ms: float | None = None, view: dict[str, Any] | None = None) -> Outcome:
        """Apply the caregiver's object; raises a ``GiveError`` and changes nothing if it can't."""
        if self.probe is not None:
            raise ProbePending(f"retention probe {self.probe.number} of {self.probe.of} is waiting; "
                               "the training trials come after the probes")
        if self.ended or self.prompt is None:
            raise SessionOver("the session has ended; no more objects can be given")
        if iteration is not None and iteration != self.prompt.iteration:
            raise StaleIteration(f"iteration {iteration} is not the current one ({self.prompt.iteration})")
        if object_id not in {o.id for o in self.study.objects}:
            raise UnknownObject(f"unknown object {object_id!r}; objects are "
                                f"{', '.join(o.id for o in self.study.objects)}")
        picture, view = self._view(object_id, image, view)
        current = self.prompt.iteration
        self._emit("object_given", ev.object_given(current, object_id, view, reaction_time_ms))
        reaction = self.robot.receive(ONE_ROW, np.asarray([self.study.object_index(object_id)]), [picture])
        outcome = ev.outcome(self.study, reaction, 0)
        self._emit("outcome", outcome)
        self.last_outcome = outcome
        if self.ended:
            self._emit("session_ended", ev.session_ended(current, reaction.end_reason[0]))
            self.prompt = None
        else:
            self._next_prompt()
        return Outcome(current, outcome["reward"], outcome["expression"], outcome["sound"], self.prompt, self.ended)

    def answer_probe(self, number: int, object_id: str, reaction_time_ms: float | None = None) -> ProbeAnswer:
        """The participant's object for retention probe ``number``; nothing is shown and the robot learns nothing."""
        probe = self.probe
        if probe is None:
            raise NoProbePending("no retention probe is waiting" + (": the session has ended" if self.ended else ""))
        if number != probe.number:
            raise StaleIteration(f"probe {number} is not the current one ({probe.number})")
        if object_id not in {o.id for o in self.study.objects}:
            raise UnknownObject(f"unknown object {object_id!r}; objects are "
                                f"{', '.join(o.id for o in self.study.objects)}")
        correct = self.study.objects[self.study.object_index(object_id)].satisfies == probe.need
        self._emit("probe_answered", ev.probe_answered(number, object_id, correct, reaction_time_ms))
        self.probes_answered += 1
        self._next_probe_or_prompt()
        return ProbeAnswer(number, correct, self.probe, self.prompt)

    def _view(self, object_id: str, image: bytes | None,
              view: dict[str, Any] | None) -> tuple[np.ndarray | None, dict[str, Any] | None]:
        """The picture the robot sees (decoded before anything changes) and its event record."""
        if image is not None:
            picture = self._decoded(image) if self.robot.perceiver.needs_views else None
            digest = hashlib.sha256(image).hexdigest()
            self.images[digest] = image
            return picture, {"kind": "image", "sha256": digest}
        if view is not None and view.get("kind") == "rendered":
            return self._render(object_id, int(view["seed"])), {"kind": "rendered", "seed": int(view["seed"])}
        if self.robot.perceiver.needs_views:
            assert self.prompt is not None, "a give always answers a prompt"
            seed = rendered_view_seed(self.seed, self.session_index, self.prompt.iteration)
            return self._render(object_id, seed), {"kind": "rendered", "seed": seed}
        return None, None

    @staticmethod
    def _decoded(image: bytes) -> np.ndarray:
        """Pixels for a perceiver that looks; a symbolic one never decodes (an image is only a record)."""
        from babblelab.images.decode import ImageError, decode_image

        try:
            return decode_image(image)
        except ImageError as error:
            raise ImageRejected(str(error)) from None

    def _render(self, object_id: str, seed: int) -> np.ndarray | None:
        if not self.robot.perceiver.needs_views:
            return None
        from babblelab.images.render import rendered_view

        return rendered_view(object_id, seed)

    def consent(self) -> None:
        if not self.consented:
            self.consented = True
            self._emit("consent_given", {})

    def answer_questionnaire(self, answers: Mapping[str, Any]) -> None:
        if self.questionnaire is not None:
            raise QuestionnaireError("the questionnaire was already answered")
        data = _checked_answers(answers)
        self.questionnaire = data
        self._emit("questionnaire_answered", data)

    def note_body(self, body: str, connected: bool, detail: str) -> None:
        """Record that the robot body came or went; it changes nothing the robot's mind does."""
        self._emit("body_status", ev.body_status(body, connected, detail))

    def abandon(self) -> None:
        if not self.ended:
            iteration = self.prompt.iteration - 1 if self.prompt else int(self.robot.iteration[0])
            self.robot.abandon(ONE_ROW)
            self.prompt = None
            self._emit("session_ended", ev.session_ended(iteration, END_REASONS.index("abandoned")))

    # Replay ---------------------------------------------------------------------------------
    @classmethod
    def replay(cls, study: Study, events: Iterable[Event | Mapping[str, Any]], images: Mapping[str, bytes] | None = None,
               memory: RobotMemory | None = None) -> Session:
        """Rebuild a session from its stored events, verifying every derived event. A session
        that continued a programme's robot needs ``memory``, the fold of the earlier sessions."""
        recorded = _as_events(events)
        if not recorded or recorded[0].type != "session_started":
            raise ReplayError("a session log must begin with session_started")
        start = recorded[0].data
        if "robot_memory" in start and memory is None:
            raise ReplayError("this session continues a programme's robot: replay it after the participant's "
                              "earlier sessions (babblelab.session.programme.replay_programme)")
        session = cls(study, start["condition"], start["seed"], start["session_index"], start["perception"], memory)
        session._begin()
        session.catch_up(recorded, images)
        return session

    def catch_up(self, events: Iterable[Event | Mapping[str, Any]], images: Mapping[str, bytes] | None = None) -> None:
        """Fold stored events into this session: those it already has are verified, the inputs
        among the others applied, and every event they derive verified against the log. So a
        replayed session can follow a growing log without replaying it from the start."""
        recorded = _as_events(events)
        known = len(self.events)
        seqs = [e.seq for e in recorded]
        if seqs and (seqs != list(range(seqs[0], seqs[0] + len(seqs))) or seqs[0] > known):
            raise ReplayError(f"the log must continue this session's {known} events without a gap")
        for event in recorded:
            if event.seq >= known:
                self._apply_input(event, images or {})
        self._check_same(recorded)

    def _apply_input(self, event: Event, images: Mapping[str, bytes]) -> None:
        if event.type == "object_given":
            self._check_same_prefix(event.seq)
            view = event.data.get("view")
            image = None
            if view and view.get("kind") == "image":
                image = images.get(view["sha256"])
                if image is None:
                    raise ReplayError(f"image {view['sha256']} of event {event.seq} is missing")
            self.give(event.data["object"], event.data["iteration"], image,
                      event.data.get("reaction_time_ms"), view if image is None else None)
        elif event.type == "consent_given":
            self.consent()
        elif event.type == "questionnaire_answered":
            self.answer_questionnaire(event.data)
        elif event.type == "session_ended" and event.data.get("reason") == "abandoned":
            self.abandon()
        elif event.type == "probe_answered":
            self._check_same_prefix(event.seq)
            self.answer_probe(event.data["probe"], event.data["object"], event.data.get("reaction_time_ms"))
        elif event.type == "body_status":
            self.note_body(event.data["body"], event.data["connected"], event.data["detail"])

    def _check_same_prefix(self, upto: int) -> None:
        if len(self.events) != upto:
            raise ReplayError(f"replay produced {len(self.events)} events before event {upto}")

    def _check_same(self, recorded: list[Event]) -> None:
        for theirs in recorded:
            mine = self.events[theirs.seq] if 0 <= theirs.seq < len(self.events) else None
            if mine is None or (mine.type, mine.data) != (theirs.type, theirs.data):
                raise ReplayError(f"event {theirs.seq} ({theirs.type}) differs on replay: "
                                  f"stored {theirs.data}, replayed {None if mine is None else mine.data}")
        if recorded and len(self.events) != recorded[-1].seq + 1:
            raise ReplayError(f"replay produced {len(self.events)} events, the log has {recorded[-1].seq + 1}")

    # Inspection -----------------------------------------------------------------------------
    def robot_digest(self) -> str:
        return self.robot.digest(0)

    def snapshot(self) -> dict[str, Any]:
        state = self.robot.snapshot(0)
        outcomes = [e.data for e in self.events if e.type == "outcome"]
        state.update({
            "condition": self.condition,
            "ended": self.ended,
            "end_reason": self.end_reason,
            "prompt": None if self.prompt is None else {"iteration": self.prompt.iteration, "word": self.prompt.word},
            "mar": [o["mar"] for o in outcomes],
            "rewards": [o["reward"] for o in outcomes],
            "expressions": [o["expression"] for o in outcomes][-5:],
        })
        return state


SAM_DIMENSIONS = ("valence", "arousal", "dominance")
# Every questionnaire answer (SAM, Likert, Godspeed) is a whole number on this scale: the rule the
# session applies to an answer, the server's schema to a request and the analysis to an export.
RATING_LOW, RATING_HIGH = 1, 5
# Kept in the event only when answered: logs from before Godspeed have no such key, and a
# replay must rebuild every stored event exactly.
_SECTIONS_KEPT_ONLY_WHEN_ANSWERED = ("godspeed",)


def _as_events(events: Iterable[Event | Mapping[str, Any]]) -> list[Event]:
    return [e if isinstance(e, Event) else Event.from_dict(e) for e in events]


def _questionnaire_items() -> dict[str, tuple[str, ...]]:
    from babblelab.study.config import LIKERT_ITEMS
    from babblelab.study.godspeed import GODSPEED_ITEM_IDS

    return {"sam": SAM_DIMENSIONS, "likert": tuple(LIKERT_ITEMS), "godspeed": GODSPEED_ITEM_IDS}


def _rating(value: Any, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not RATING_LOW <= value <= RATING_HIGH:
        raise QuestionnaireError(f"{where} must be a whole number from {RATING_LOW} to {RATING_HIGH}, got {value!r}")
    return value


def _checked_section(section: str, given: Any, items: tuple[str, ...]) -> dict[str, int]:
    if not isinstance(given, Mapping):
        raise QuestionnaireError(f"{section} must be an object of item: score")
    unknown = sorted(set(given) - set(items))
    if unknown:
        raise QuestionnaireError(f"unknown questionnaire item(s): {', '.join(f'{section}.{k}' for k in unknown)}")
    return {k: _rating(given[k], f"{section}.{k}") for k in items if k in given}


def _checked_answers(answers: Mapping[str, Any]) -> dict[str, Any]:
    comments = answers.get("comments") or ""
    if not isinstance(comments, str) or len(comments) > 5000:
        raise QuestionnaireError("comments must be text of at most 5000 characters")
    checked = {}
    for section, items in _questionnaire_items().items():
        given = answers.get(section)
        if given is None and section in _SECTIONS_KEPT_ONLY_WHEN_ANSWERED:
            continue
        checked[section] = _checked_section(section, given or {}, items)
    return {**checked, "comments": comments}
