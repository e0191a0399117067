"""Live sessions: the participant operations over the durable event log.

An operation has three steps:
1. read: find the session by its token's hash, and its highest stored seq; take the
   in-memory engine from the cache if it holds exactly that log, else replay the log;
2. act on the engine, outside any transaction (perception may take tens of ms and a
   new SIFT robot seconds, which must not hold SQLite's single write lock);
3. write: in one transaction (group-committed), check that the log still ends
   at the seq read in step 1, insert every event the engine has beyond it, commit, and
   only then reply.
The in-memory ``Session`` is therefore a cache of the fold over the log. It is taken out
of the cache for the duration of an operation (two threads never share one object) and
put back only after its events are committed. If the log moved on meanwhile (another
request or process), or the insert hits UNIQUE(session_id, seq), the work is thrown
away and the operation starts again from the log, answering from it.
"""

from __future__ import annotations

import base64
import binascii
import logging
import secrets
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timedelta
from typing import Any, TypeVar, cast

from pydantic import ValidationError
from sqlalchemy import Engine
from sqlalchemy.exc import IntegrityError, OperationalError
from sqlalchemy.orm import Session as DBSession

from babblelab.images.decode import ImageError, ImageTooLarge, check_png_header
from babblelab.server import programme, redact
from babblelab.server.body_stages import BodyStages
from babblelab.server.cache import SessionCache
from babblelab.server.calendar import programme_calendar
from babblelab.server.errors import ApiError
from babblelab.server.limits import DEFAULT_MAX_IMAGE_PIXELS
from babblelab.server.previews import SECRET_NAME as PREVIEW_SECRET
from babblelab.server.previews import BadPreview, check_preview
from babblelab.server.schemas import (
    SECTION_MODELS,
    GiveRequest,
    GiveResponse,
    GodspeedItemInfo,
    GodspeedSeriesInfo,
    JoinRequest,
    JoinResponse,
    LikertItem,
    ObjectInfo,
    ProbePrompt,
    ProbeRequest,
    ProbeResponse,
    ProgrammeInfo,
    Prompt,
    QuestionnaireFlags,
    QuestionnaireRequest,
    RecruitmentInfo,
    SessionState,
    StudyEntry,
    StudyInfo,
)
from babblelab.session import (
    Event,
    GiveError,
    NoProbePending,
    ProbePending,
    QuestionnaireError,
    Session,
    SessionOver,
    StaleIteration,
)
from babblelab.session.engine import RobotMemory
from babblelab.session.programme import PastSession, replay_programme
from babblelab.store import repo
from babblelab.store.db import read_only_factory, session_factory
from babblelab.store.models import ParticipantRow, SessionRow, StudyRow, utcnow
from babblelab.store.programme import participant_plan
from babblelab.store.repo import LogMoved
from babblelab.store.writer import writer_for
from babblelab.study import Study, parse_study
from babblelab.study.config import LIKERT_ITEMS
from babblelab.study.godspeed import GODSPEED_ITEMS, GODSPEED_SERIES

log = logging.getLogger("babblelab.server")
T = TypeVar("T")
DEFAULT_MAX_IMAGE_BYTES = 2 * 1024 * 1024
LOCK_STRIPES = 1024  # per-session locks, striped by token hash so their number stays bounded
ATTEMPTS = 4  # a conflicting insert is retried against the reloaded log this many times


def object_picture_url(sha256: str) -> str:
    return f"/api/object-pictures/{sha256}"


def word_audio_url(word: str) -> str:
    return f"/api/audio/word/{word}.wav"


def sound_url(sound: str) -> str:
    return f"/api/audio/feedback/{sound}.wav"


@dataclass
class Context:
    """What an operation sees: the session row (detached), the study and the up-to-date engine."""

    row: SessionRow
    study: Study
    engine: Session
    updates: dict[str, Any] = field(default_factory=dict)  # session-row columns to write with the events

    def update_row(self, **values: Any) -> None:
        self.updates.update(values)
        for key, value in values.items():
            setattr(self.row, key, value)


class LiveService:
    def __init__(self, engine: Engine, max_image_bytes: int = DEFAULT_MAX_IMAGE_BYTES, cache_size: int = 1000,
                 max_image_pixels: int = DEFAULT_MAX_IMAGE_PIXELS):
        self.engine = engine
        self.clock = utcnow  # what day it is, for programme schedules
        self.write = session_factory(engine)
        self.read = read_only_factory(engine)
        self.max_image_bytes = max_image_bytes
        self.max_image_pixels = max_image_pixels
        self.cache = SessionCache(cache_size)
        self._known: SessionCache = SessionCache(cache_size)  # token hash -> (session row, study) for the fast path
        # (study id, version) -> (its parsed config, object id -> picture sha256); a version never changes.
        self._studies: dict[tuple[int, int], tuple[Study, dict[str, str]]] = {}
        self._current: dict[tuple[int, int], Study] = {}  # (study id, version) -> config, for joins
        self._studies_lock = threading.Lock()
        self._stripes = [threading.Lock() for _ in range(LOCK_STRIPES)]
        # Every write goes through one writer thread that group-commits (babblelab.store.writer).
        self.writer = writer_for(engine)
        self.bodies = BodyStages(self.record_body)  # the robots playing what the browser shows

    def record_body(self, body: str, token: str, connected: bool, detail: str) -> None:
        """The robot body came or went: a ``body_status`` event in the session's log."""
        self._operate(token, lambda ctx: ctx.engine.note_body(body, connected, detail))

    # Studies ----------------------------------------------------------------------------------

    def study_of(self, row: StudyRow) -> Study:
        """The study's current version, parsed once per process (a version is immutable; a change is a new one)."""
        with self._studies_lock:
            study = self._current.get((row.id, row.version))
        if study is None:
            study = parse_study(row.config_toml, source=f"study {row.slug}")
            redact.protect_parameter(study.recruitment.participant_id_param)  # the panel id resumes a session
            with self._studies_lock:
                self._current[(row.id, row.version)] = study
        return study

    def load_studies(self) -> None:
        """Parse every study now, so each one's panel id parameter is redacted from the first request on."""
        with self.read() as db, db.begin():
            for row in repo.list_studies(db):
                self.bodies.prepare(self.study_of(row))

    def study_of_session(self, db: DBSession, row: SessionRow) -> Study:
        """The config a session ran: its own study version, whatever the study's current one."""
        return self._version(db, row.study_id, row.study_version)[0]

    def _version(self, db: DBSession, study_id: int, version: int) -> tuple[Study, dict[str, str]]:
        """The config a session ran (its study version) and that version's object pictures."""
        with self._studies_lock:
            cached = self._studies.get((study_id, version))
        if cached is None:
            row = repo.study_version(db, study_id, version)
            cached = (parse_study(row.config_toml, source=f"study {study_id} version {version}"), dict(row.pictures))
            redact.protect_parameter(cached[0].recruitment.participant_id_param)
            with self._studies_lock:
                self._studies[(study_id, version)] = cached
        return cached

    def fixed_vocabulary_words(self) -> set[str]:
        """Every word of the stored studies' fixed vocabularies (``vocabulary.words``)."""
        with self.read() as db, db.begin():
            studies = [self.study_of(row) for row in repo.list_studies(db)]
        return {word for study in studies for word in (study.vocabulary.words or ())}

    def object_picture(self, sha256: str) -> tuple[bytes, str] | None:
        with self.read() as db, db.begin():
            row = repo.object_picture(db, sha256)
            return (row.data, row.media_type) if row is not None else None

    def pictures_of(self, row: SessionRow) -> dict[str, str]:
        with self._studies_lock:
            cached = self._studies.get((row.study_id, row.study_version))
        return cached[1] if cached is not None else {}

    # Operations -------------------------------------------------------------------------------

    def study_entry(self, slug: str) -> StudyEntry:
        """What the app needs before joining: which URL parameters the study's panel link carries."""
        with self.read() as db, db.begin():
            row = repo.study_by_slug(db, slug)
            if row is None:
                raise ApiError(404, f"no study {slug!r}")
            study = self.study_of(row)
        panel = study.panel()
        info = RecruitmentInfo(provider=panel.provider, id_param=panel.participant_id_param,
                               keep_params=list(panel.keep_params)) if panel else None
        return StudyEntry(slug=study.slug, title=study.title, recruitment=info)

    def join(self, slug: str, pilot_asked: bool, request: JoinRequest) -> JoinResponse:
        """Find or make the participant, resume their unfinished session or open one, store it;
        the robot starts outside the lock (see below)."""
        if request.invite is not None and (request.external_id is not None or request.preview is not None):
            raise ApiError(422, "an invite code comes alone: it already names the participant")

        def unit(db: DBSession) -> tuple[JoinResponse, SessionRow | None]:
            study_row = repo.study_by_slug(db, slug, for_update=True)
            if study_row is None:
                raise ApiError(404, f"no study {slug!r}")
            study = self.study_of(study_row)
            pilot = self._pilot_join(db, slug, pilot_asked, request.preview)
            participant, returning = self._participant(db, study_row, study, request, pilot)
            if study.programme.enabled:
                return self._programme_join(db, study_row, study, participant)
            if returning:
                unfinished = repo.unfinished_session(db, participant.id)
                if unfinished is not None:  # the same person is back: resume, with a fresh token
                    token = repo.resume_token(db, unfinished)
                    return JoinResponse(session_token=token, session_id=unfinished.id), unfinished
                panel = study.panel()
                repeats = panel.allow_repeats if panel else True
                if request.external_id is not None and not repeats and repo.has_taken_part(db, participant.id):
                    raise ApiError(409, "you have already taken part in this study")
            new = repo.open_session(db, study_row, study, participant)
            return JoinResponse(session_token=new.token, session_id=new.row.id), new.row

        reply, _row = self._retry(lambda: self.writer.run(unit))
        if reply.session_token is None:
            return reply  # a programme participant between sessions: nothing was opened
        # Starting the robot (seconds for a SIFT perceiver) happens in the first operation,
        # outside the write lock; a session row without events is started there lazily, so a
        # crash between the two transactions leaves nothing half-made.
        self.state(reply.session_token)
        return reply

    def _programme_join(self, db: DBSession, study_row: StudyRow, study: Study,
                        participant: ParticipantRow) -> tuple[JoinResponse, SessionRow | None]:
        """Resume the session under way, open the one that is due, or (too early, or after the
        programme) open nothing and say when to come back."""
        unfinished = repo.unfinished_session(db, participant.id)
        rows = repo.programme_sessions_of(db, participant.id)
        plans = participant_plan(rows, study.programme, self.clock())
        if unfinished is not None:
            info = programme.info_for_session(plans, unfinished, study.programme, study.language)
            token = repo.resume_token(db, unfinished)
            return JoinResponse(session_token=token, session_id=unfinished.id, programme=info), unfinished
        upcoming = programme.next_session(plans)
        if upcoming is None or upcoming.status == "not_yet":
            return JoinResponse(session_token=None, session_id=None,
                                programme=programme.info_between_sessions(plans, study.language)), None
        new = repo.open_session(db, study_row, study, participant, programme_session=upcoming.number)
        info = programme.info_for_session(plans, new.row, study.programme, study.language)
        return JoinResponse(session_token=new.token, session_id=new.row.id, programme=info), new.row

    def _participant(self, db: DBSession, study_row: StudyRow, study: Study, request: JoinRequest,
                     pilot: bool) -> tuple[ParticipantRow, bool]:
        """(participant, whether they were known before): by invite, by panel id, or a new one."""
        if request.invite is not None:
            participant = repo.participant_by_invite(db, study_row, request.invite)
            if participant is None:
                raise ApiError(404, "unknown invite code for this study")
            return participant, True
        if study.programme.enabled:
            raise ApiError(403, "this study is a training programme: join it through your personal link")
        params = _kept_params(study, request)
        if request.external_id is not None:
            known = repo.participant_by_external_id(db, study_row, request.external_id, pilot)
            if known is not None:
                return known, True
        return repo.new_participant(db, study_row, pilot, request.external_id, params or None), False

    def _pilot_join(self, db: DBSession, slug: str, pilot_asked: bool, preview: str | None) -> bool:
        """Only an admin-made preview link makes a pilot session; asking for one without it is refused."""
        if preview is None:
            if pilot_asked:
                raise ApiError(403, "pilot sessions come only from a preview link made by an admin "
                                    "(babblelab study preview SLUG)")
            return False
        try:
            check_preview(repo.server_secret(db, PREVIEW_SECRET, create=False), slug, preview)
        except BadPreview as error:
            raise ApiError(403, str(error)) from None
        return True

    def state(self, token: str) -> SessionState:
        study, state = self._operate(token, lambda ctx: (ctx.study, self._state(ctx)), fast=False)
        if state.consented:
            self._say(study, token, state.probe or state.prompt)
        return state

    def _say(self, study: Study, token: str, prompt: Prompt | ProbePrompt | None) -> None:
        """A robot body says the word the browser is about to show, after the commit that chose it:
        a training prompt's, and a retention probe's too, since a probe asks for what the robot's
        own voice taught."""
        stage = self.bodies.for_study(study)
        if stage is not None and prompt is not None:
            which = f"probe {prompt.probe}" if isinstance(prompt, ProbePrompt) else f"trial {prompt.iteration}"
            stage.babble(token, which, prompt.word)
            prompt.spoken_by_robot = stage.speaks

    def consent(self, token: str) -> SessionState:
        def op(ctx: Context) -> SessionState:
            if not ctx.engine.consented:
                ctx.engine.consent()
            return self._state(ctx)

        return self._operate(token, op)

    def give(self, token: str, request: GiveRequest) -> GiveResponse:
        image = self._decode_image(request.image)  # before any transaction: bad bytes change nothing

        def op(ctx: Context) -> GiveResponse:
            stored = outcome_reply(ctx.engine.events, request.iteration)
            if stored is not None:
                _check_same_object(ctx.engine.events, request)
                return stored  # a resend: answered from the log, nothing applied
            self._check_can_give(ctx, request)
            # Only a client-measured time is recorded: the server's own clock is in the events' ``at``.
            reaction = request.reaction_time_ms

            try:
                ctx.engine.give(request.object, iteration=request.iteration, image=image, reaction_time_ms=reaction)
            except (StaleIteration, SessionOver, ProbePending) as error:
                raise ApiError(409, str(error)) from None
            except GiveError as error:  # unknown object, rejected image
                raise ApiError(422, str(error)) from None
            if ctx.engine.ended:
                ctx.update_row(ended_at=utcnow(), completion_code=_completion_code(ctx.study),
                               status="questionnaire" if _asks_questionnaire(ctx.study) else "done")
            reply = outcome_reply(ctx.engine.events, request.iteration)
            if reply is None:  # the engine broke its contract; refuse rather than guess
                raise RuntimeError("give appended no outcome")
            return reply

        study, reply = self._operate(token, lambda ctx: (ctx.study, op(ctx)))
        stage = self.bodies.for_study(study)
        if stage is not None:  # after the commit, as the browser gets the reply
            stage.show(token, reply.expression)
        self._say(study, token, reply.next)
        return reply

    def probe(self, token: str, request: ProbeRequest) -> ProbeResponse:
        """The participant's object for a retention probe: recorded, never judged aloud, learned from by nobody."""

        def op(ctx: Context) -> ProbeResponse:
            stored = probe_reply(ctx.engine.events, request.probe)
            if stored is not None:
                _check_same_probe_object(ctx.engine.events, request)
                return stored  # a resend: answered from the log, nothing applied
            if not ctx.engine.consented:
                raise ApiError(409, "consent first: POST /api/session/consent")
            try:
                ctx.engine.answer_probe(request.probe, request.object, request.reaction_time_ms)
            except (StaleIteration, NoProbePending) as error:
                raise ApiError(409, str(error)) from None
            except GiveError as error:  # an unknown object
                raise ApiError(422, str(error)) from None
            reply = probe_reply(ctx.engine.events, request.probe)
            if reply is None:
                raise RuntimeError("a probe's answer appended no event")
            return reply

        # A robot body says the next probe's word, or the first training prompt's; it shows no
        # expression, as a probe has none.
        study, reply = self._operate(token, lambda ctx: (ctx.study, op(ctx)))
        self._say(study, token, reply.next_probe or reply.next)
        return reply

    def questionnaire(self, token: str, request: QuestionnaireRequest) -> SessionState:
        def op(ctx: Context) -> SessionState:
            if ctx.engine.questionnaire is not None:
                return self._state(ctx)  # once only: a resend gets the stored answer's state
            if not ctx.engine.ended:
                raise ApiError(409, "the questionnaire comes after the last trial")
            if ctx.engine.end_reason == "abandoned":
                raise ApiError(409, "this session was ended for inactivity; it takes no questionnaire")
            answers = _questionnaire_answers(ctx.study, request)
            try:
                ctx.engine.answer_questionnaire(answers)
            except QuestionnaireError as error:
                raise ApiError(422, str(error)) from None
            ctx.update_row(status="done")
            return self._state(ctx)

        return self._operate(token, op)

    # Abandonment --------------------------------------------------------------------------------

    def abandon_idle(self, now: datetime | None = None) -> list[str]:
        """End every running session idle for its study's ``[end] abandon_after_minutes``; their ids.

        The log stays the truth: abandonment is the engine's own ``session_ended`` event (reason
        ``abandoned``), appended like any other, only if the log still ends where it did when the
        session was found idle. A participant who acted meanwhile wins; several server processes
        sweeping at once append it once.
        """
        now = now or utcnow()
        with self.read() as db, db.begin():
            running = repo.running_sessions(db)
            studies = {row.id: self.study_of_session(db, row) for row, _, _ in running}  # its own version
        abandoned = []
        for row, last_seq, last_at in running:
            study = studies[row.id]
            if now - last_at < timedelta(minutes=study.end.abandon_after_minutes):
                continue
            with self._stripes[int(row.token_hash[:8], 16) % len(self._stripes)]:
                try:
                    if self._abandon(row, study, last_seq, now):
                        abandoned.append(row.id)
                except (ApiError, IntegrityError, LogMoved):
                    continue  # the participant (or another sweep) came first: the log decides
        return abandoned

    def _abandon(self, row: SessionRow, study: Study, last_seq: int, now: datetime) -> bool:
        engine = self.cache.take(row.id)
        if engine is None or len(engine.events) != last_seq + 1:
            with self.read() as db, db.begin():
                log_rows = repo.events_of(db, row.id)
                images = repo.images_for(db, log_rows)
                past = self._past(db, row, study)
            engine = self._rebuild(row, study, log_rows, images, past)
        if engine.ended or len(engine.events) != last_seq + 1:
            return False
        engine.abandon()
        self._append(row.token_hash, row.id, last_seq, engine.events[last_seq + 1:], engine,
                     {"status": "abandoned", "ended_at": now})
        self.cache.put(row.id, engine)
        return True

    # Machinery --------------------------------------------------------------------------------

    def _operate(self, token: str, op: Callable[[Context], T], fast: bool = True) -> T:
        """Read, act, write (see the module docstring); an op that adds no event writes nothing."""
        if not token:
            raise ApiError(401, "missing session token (Authorization: Bearer <token>)")
        token_hash = repo.hash_token(token)
        # Requests of one session queue here, so the second finds the first's engine in the
        # cache instead of replaying the whole log (seconds with SIFT) while the first runs.
        with self._stripes[int(token_hash[:8], 16) % len(self._stripes)]:
            if fast:
                done, result = self._fast_attempt(token_hash, op)
                if done:
                    return cast(T, result)  # done: the op ran and returned it
            return self._retry(lambda: self._attempt(token, token_hash, op))

    def _fast_attempt(self, token_hash: str, op: Callable[[Context], T]) -> tuple[bool, T | None]:
        """A write on a cached session, skipping the read step: the write step's check that the
        log still ends where the cached engine does (and that the token is still valid) is what
        makes this safe. Anything unusual falls back to the full read-act-write cycle."""
        known = self._known.take(token_hash)
        if known is None:
            return False, None
        row, study = known
        engine = self.cache.take(row.id)
        if engine is None:
            return False, None
        last_seq = len(engine.events) - 1
        ctx = Context(row, study, engine)
        try:
            result = op(ctx)
        except Exception:
            if len(engine.events) == last_seq + 1:
                self.cache.put(row.id, engine)  # untouched; the full cycle will redo and answer
            return False, None
        new = engine.events[last_seq + 1:]
        if not new and not ctx.updates:
            self.cache.put(row.id, engine)
            return False, None  # nothing to write means nothing checked the token: take the full cycle
        try:
            self._append(token_hash, row.id, last_seq, new, engine, ctx.updates)
        except (ApiError, IntegrityError, LogMoved, OperationalError):
            return False, None  # the engine (and row snapshot) are ahead of the log: both dropped
        self._finish(token_hash, row, study, engine)
        return True, result

    def _finish(self, token_hash: str, row: SessionRow, study: Study, engine: Session) -> None:
        # Pictures are in the images table once committed; the cached engine need not hold them.
        getattr(engine, "images", {}).clear()
        self.cache.put(row.id, engine)
        self._known.put(token_hash, (row, study))

    def _attempt(self, token: str, token_hash: str, op: Callable[[Context], T]) -> T:
        with self.read() as db, db.begin():
            found = repo.session_with_last_seq(db, token)
            if found is None:
                raise ApiError(401, "unknown session token")
            row, last_seq = found
            study = self.study_of_session(db, row)
            engine = self.cache.take(row.id)
            if engine is not None and len(engine.events) > last_seq + 1:
                engine = None  # ahead of the log cannot happen (a failed write drops it); never trust it
            known = len(engine.events) - 1 if engine is not None else -1
            log_rows, images, past = None, None, []
            if last_seq > known:  # only what another process (or a lost reply) added since
                log_rows = repo.events_of(db, row.id, after_seq=known)
                images = repo.images_for(db, log_rows)
            if engine is None:
                past = self._past(db, row, study)
        # Rebuilding the robot (a replay, a catch-up or a start) is CPU work: done with the connection returned.
        if engine is None:
            engine = self._rebuild(row, study, log_rows, images, past)
        elif log_rows:
            engine.catch_up([Event(seq=e.seq, type=e.type, data=e.data) for e in log_rows], images)
        ctx = Context(row, study, engine)
        try:
            result = op(ctx)
        except Exception:
            if len(engine.events) == last_seq + 1:  # untouched (every refusal changes nothing): keep it
                self.cache.put(row.id, engine)
            raise
        new = engine.events[last_seq + 1:]
        if new or ctx.updates:
            self._append(token_hash, row.id, last_seq, new, engine, ctx.updates)
        self._finish(token_hash, row, study, engine)
        return result

    def _append(self, token_hash: str, row_id: str, last_seq: int, new: list[Event], engine: Session,
                updates: dict[str, Any]) -> None:
        """The write step: ``new`` is stored only if the log still ends at ``last_seq`` (else LogMoved)."""
        images = getattr(engine, "images", {})
        views = {(e.data.get("view") or {}).get("sha256") for e in new if e.type == "object_given"}
        append = repo.Append(row_id, token_hash, last_seq, new,
                             images={sha: images[sha] for sha in views if sha is not None and sha in images}, updates=updates)
        try:
            self.writer.run(append)
        except repo.TokenGone:
            raise ApiError(401, "unknown session token") from None  # the token was replaced meanwhile

    def _retry(self, attempt: Callable[[], T]) -> T:
        for number in range(ATTEMPTS):
            try:
                return attempt()
            except (IntegrityError, LogMoved):
                # Another request or process appended first. Its commit is in the log now;
                # the next attempt reloads from the log and answers from it.
                log.info("the log moved on, redoing from it (attempt %d)", number + 1)
            except OperationalError as error:
                if not _is_transient(error) or number == ATTEMPTS - 1:
                    raise
                log.warning("transient database error, retrying: %s", error.orig)
        raise ApiError(409, "the session changed concurrently too many times; fetch the state and retry")

    def _past(self, db: DBSession, row: SessionRow, study: Study) -> list[PastSession]:
        """The earlier sessions a persistent programme robot is folded from (none otherwise)."""
        if study.programme.robot != "persistent":
            return []
        return programme.earlier_sessions(db, row, self.study_of_session)

    def memory_before(self, db: DBSession, row: SessionRow, study: Study) -> RobotMemory | None:
        """What ``row``'s robot started from: the fold of the participant's earlier programme sessions."""
        return replay_programme(self._past(db, row, study))[1]

    @staticmethod
    def _rebuild(row: SessionRow, study: Study, log_rows: list[Any] | None, images: dict[str, bytes] | None,
                 past: list[PastSession]) -> Session:
        """The engine from the stored log (after the earlier sessions a persistent programme robot
        continues); a session without events starts its robot afresh."""
        memory = replay_programme(past)[1]
        if not log_rows:  # a new session (or one whose start was interrupted)
            return Session.start(study, condition=row.condition, seed=row.seed, session_index=row.session_index,
                                 memory=memory)
        events = [Event(seq=e.seq, type=e.type, data=e.data) for e in log_rows]
        return Session.replay(study, events, images=images or {}, memory=memory)

    def _check_can_give(self, ctx: Context, request: GiveRequest) -> None:
        if not ctx.engine.consented:
            raise ApiError(409, "consent first: POST /api/session/consent")
        if ctx.engine.probe is not None:
            raise ApiError(409, f"retention probe {ctx.engine.probe.number} is waiting: answer it with "
                                "POST /api/session/probe; the training trials come after the probes")
        prompt = ctx.engine.prompt
        if ctx.engine.ended or prompt is None:
            raise ApiError(409, f"the session has ended; iteration {request.iteration} was never prompted")
        if request.iteration != prompt.iteration:
            raise ApiError(409, f"iteration {request.iteration} is not the pending one; the pending iteration is {prompt.iteration}")
        if request.object not in {o.id for o in ctx.study.objects}:
            known = ", ".join(o.id for o in ctx.study.objects)
            raise ApiError(422, f"unknown object {request.object!r}; objects are {known}")

    def _decode_image(self, text: str | None) -> bytes | None:
        if text is None or text == "":
            return None
        if text.startswith("data:"):
            header, _, text = text.partition(",")
            if header.lower() != "data:image/png;base64":
                raise ApiError(422, "image must be a PNG: data:image/png;base64,…")
        if len(text) > (self.max_image_bytes * 4) // 3 + 4:
            raise ApiError(413, f"image is larger than {self.max_image_bytes} bytes")
        try:
            data = base64.b64decode(text, validate=True)
        except (binascii.Error, ValueError):
            raise ApiError(422, "image is not valid base64") from None
        try:  # the header only: an image bomb is refused before any pixel is decoded
            check_png_header(data, self.max_image_pixels)
        except ImageTooLarge as error:
            raise ApiError(413, f"image: {error}") from None
        except ImageError as error:
            raise ApiError(422, f"image: {error}") from None
        return data

    def _state(self, ctx: Context) -> SessionState:
        engine, study = ctx.engine, ctx.study
        phase = _phase(engine, study)
        prompt = engine.prompt if not engine.ended else None
        answered = engine.last_outcome["iteration"] if engine.last_outcome is not None else None
        last = outcome_reply(engine.events, answered) if answered is not None else None
        if prompt is not None:
            iteration = prompt.iteration
        else:
            iteration = answered if answered is not None else 0
        return SessionState(
            session_id=ctx.row.id,
            study=study_info(study, self.pictures_of(ctx.row)),
            consented=engine.consented,
            phase=phase,
            iteration=iteration,
            prompt=Prompt(iteration=prompt.iteration, word=prompt.word, audio_url=word_audio_url(prompt.word)) if prompt else None,
            last_outcome=last,
            completion_code=ctx.row.completion_code if phase == "done" else None,
            completion_url=self._completion_url(ctx) if phase == "done" else None,
            preview=ctx.row.pilot,
            programme=self._programme_info(ctx) if ctx.row.programme_session is not None else None,
            probe=_probe_prompt(engine.probe) if engine.probe is not None else None,
        )

    def session_calendar(self, token: str) -> str:
        """The iCalendar of the programme of the session ``token`` opens (in that session's study version)."""
        if not token:
            raise ApiError(401, "missing session token (Authorization: Bearer <token>)")
        with self.read() as db, db.begin():
            row = repo.session_by_token(db, token)
            if row is None:
                raise ApiError(401, "unknown session token")
            study = self.study_of_session(db, row)
            return self._calendar(db, study, row.participant_id)

    def participant_calendar(self, participant_id: str) -> str:
        """The iCalendar of a participant's programme, for the clinic (in the study's current version)."""
        with self.read() as db, db.begin():
            participant = db.get(ParticipantRow, participant_id)
            if participant is None:
                raise ApiError(404, f"no participant {participant_id!r}")
            study = self.study_of(repo.study_by_id(db, participant.study_id))
            return self._calendar(db, study, participant_id)

    def _calendar(self, db: DBSession, study: Study, participant_id: str) -> str:
        if not study.programme.enabled:
            raise ApiError(404, f"study {study.slug!r} is not a programme: it has no calendar")
        rows = repo.programme_sessions_of(db, participant_id)
        plans = participant_plan(rows, study.programme, self.clock())
        return programme_calendar(plans, study.messages(), study.slug, participant_id, self.clock())

    def _programme_info(self, ctx: Context) -> ProgrammeInfo:
        with self.read() as db, db.begin():
            rows = repo.programme_sessions_of(db, ctx.row.participant_id)
        rows = [ctx.row if r.id == ctx.row.id else r for r in rows]  # this one's row may be ahead of the store
        plans = participant_plan(rows, ctx.study.programme, self.clock())
        return programme.info_for_session(plans, ctx.row, ctx.study.programme, ctx.study.language)

    def _completion_url(self, ctx: Context) -> str | None:
        panel = ctx.study.panel()
        if panel is None or panel.completion_url is None or ctx.row.completion_code is None:
            return None
        external_id = None
        if "{external_id}" in panel.completion_url:  # a SONA credit link: the person's own id goes back
            with self.read() as db, db.begin():
                external_id = repo.external_id_of(db, ctx.row.participant_id)
        return panel.completion_link(ctx.row.completion_code, external_id)


# Pure helpers ---------------------------------------------------------------------------------

def _probe_prompt(probe: Any) -> ProbePrompt:
    return ProbePrompt(probe=probe.number, of=probe.of, word=probe.word, audio_url=word_audio_url(probe.word))


def probe_reply(events: list[Event], number: int) -> ProbeResponse | None:
    """The reply to a probe's object, rebuilt from the log (None if not answered)."""
    answered = next((e for e in reversed(events) if e.type == "probe_answered" and e.data["probe"] == number), None)
    if answered is None:
        return None
    after = events[answered.seq + 1:answered.seq + 3]
    next_probe = next((e.data for e in after if e.type == "probe_prompted"), None)
    babbled = next((e.data for e in after if e.type == "babbled"), None)
    return ProbeResponse(
        probe=number,
        next_probe=ProbePrompt(probe=next_probe["probe"], of=next_probe["of"], word=next_probe["word"],
                               audio_url=word_audio_url(next_probe["word"])) if next_probe else None,
        next=Prompt(iteration=babbled["iteration"], word=babbled["word"], audio_url=word_audio_url(babbled["word"]))
        if babbled else None)


def _check_same_probe_object(events: list[Event], request: ProbeRequest) -> None:
    given = next(e.data["object"] for e in events if e.type == "probe_answered" and e.data["probe"] == request.probe)
    if given != request.object:
        raise ApiError(409, f"probe {request.probe} was already answered with {given!r}, not {request.object!r}")


def _check_same_object(events: list[Event], request: GiveRequest) -> None:
    """A resend repeats the give it resends; another object for an answered iteration is a
    conflict, not a resend, and answering it with the stored outcome would mislead the client."""
    given = next((e.data["object"] for e in reversed(events)
                  if e.type == "object_given" and e.data.get("iteration") == request.iteration), None)
    if given is not None and given != request.object:
        raise ApiError(409, f"iteration {request.iteration} was already answered with {given!r}, "
                            f"not {request.object!r}")


def outcome_reply(events: list[Event], iteration: int) -> GiveResponse | None:
    """The reply to a give for ``iteration``, rebuilt from the log (None if not answered)."""
    # Searched from the end: the outcome asked for is nearly always the latest one.
    outcome = next((e for e in reversed(events) if e.type == "outcome" and e.data.get("iteration") == iteration), None)
    if outcome is None:
        return None
    after = events[outcome.seq + 1:]
    babbled = next((e for e in after if e.type == "babbled" and e.data.get("iteration") == iteration + 1), None)
    ended = babbled is None and any(e.type == "session_ended" for e in after)
    next_prompt = None
    if babbled is not None:
        word = babbled.data["word"]
        next_prompt = Prompt(iteration=iteration + 1, word=word, audio_url=word_audio_url(word))
    data = outcome.data
    return GiveResponse(iteration=iteration, reward=int(data["reward"]), expression=data["expression"],
                        sound_url=sound_url(data.get("sound") or data["expression"]), next=next_prompt, ended=ended)


def study_info(study: Study, pictures: dict[str, str] | None = None) -> StudyInfo:
    """What the app shows of a study; ``pictures`` (object id -> sha256) gives objects their own picture."""
    pictures = pictures or {}
    q = study.questionnaires
    text = study.messages()
    anchors = "godspeed_plain" if q.godspeed_wording == "plain" else "godspeed"
    return StudyInfo(
        slug=study.slug, title=study.title, language=study.language, messages=text,
        max_rounds=study.end.max_iterations, rounds_fixed=study.end.rule == "max_iterations",
        consent_text=text["consent.text"], instructions_text=text["instructions.text"], debrief_text=text["debrief.text"],
        caption=study.ui.caption, outcome_text=study.ui.outcome_text,
        objects=[ObjectInfo(id=o.id, label=study.object_label(o, text), in_sentence=study.object_in_sentence(o, text),
                            key=o.key, image_url=object_picture_url(pictures[o.id]) if o.id in pictures else None)
                 for o in study.objects],
        questionnaires=QuestionnaireFlags(sam=q.sam, likert=q.likert, godspeed=q.godspeed, comments=q.comments),
        likert_items=[LikertItem(id=k, text=text[f"likert.{k}"]) for k in LIKERT_ITEMS] if q.likert else [],
        godspeed_series=[GodspeedSeriesInfo(id=s.id, name=s.name, prompt=text[f"godspeed.prompt.{s.rates}"])
                         for s in GODSPEED_SERIES] if q.godspeed else [],
        godspeed_items=[GodspeedItemInfo(id=i.id, series=i.series, left=text[f"{anchors}.{i.id}.left"],
                                         right=text[f"{anchors}.{i.id}.right"]) for i in GODSPEED_ITEMS]
        if q.godspeed else [],
        body_view=study.body.shown_as,
    )


def _asks_questionnaire(study: Study) -> bool:
    q = study.questionnaires
    return q.sam or q.likert or q.comments or q.godspeed


def _phase(engine: Session, study: Study) -> str:
    if engine.probe is not None:
        return "probe"
    if not engine.ended:
        return "trial"
    if engine.end_reason == "abandoned":
        return "done"  # ended for inactivity: no questionnaire, no completion code
    if _asks_questionnaire(study) and engine.questionnaire is None:
        return "questionnaire"
    return "done"


# What a study that asks a section says when it is missing.
_REQUIRED_WHEN_ASKED = {
    "sam": "sam: the Self-Assessment Manikin answers are required (valence, arousal, dominance)",
    "likert": "likert: the five Likert answers are required",
    "godspeed": f"godspeed: all {len(GODSPEED_ITEMS)} Godspeed answers are required (see study.godspeed_items)",
}


def _questionnaire_answers(study: Study, request: QuestionnaireRequest) -> dict[str, Any]:
    q = study.questionnaires
    answers: dict[str, Any] = {}
    for section, required in _REQUIRED_WHEN_ASKED.items():
        asked, given = getattr(q, section), getattr(request, section)
        if asked and given is None:
            raise ApiError(422, required)
        # Refused, not dropped: answers to a section the study never showed are a client bug.
        if given is not None and not asked:
            raise ApiError(422, f"{section}: this study does not ask it; leave it out")
        answers[section] = _section(section, given).model_dump() if given is not None else None
    if request.comments and not q.comments:
        raise ApiError(422, "comments: this study does not ask for comments; leave them out")
    return {**answers, "comments": request.comments}


def _section(section: str, given: Any) -> Any:
    """An asked section's answers, checked now if the request kept them unchecked (schemas)."""
    if not isinstance(given, dict):
        return given
    try:
        return SECTION_MODELS[section].model_validate(given)
    except ValidationError as error:
        problems = "; ".join(f"{section}.{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" for e in error.errors()[:5])
        raise ApiError(422, problems) from None


def _kept_params(study: Study, request: JoinRequest) -> dict[str, str]:
    """The URL parameters to store with a new participant; anything the study does not keep is refused."""
    panel = study.panel()
    if panel is None and (request.external_id is not None or request.params):
        raise ApiError(422, "external_id, params: this study recruits from no panel (its [recruitment] provider is none)")
    unknown = sorted(set(request.params) - set(panel.keep_params if panel else ()))
    if unknown:
        raise ApiError(422, f"params: {', '.join(unknown)} not kept by this study "
                            f"(recruitment.keep_params: {', '.join(panel.keep_params if panel else ()) or 'none'})")
    return dict(request.params)


def _completion_code(study: Study) -> str:
    panel = study.panel()
    fixed = panel.completion_code if panel else None
    return fixed or secrets.token_hex(4).upper()


def _is_transient(error: OperationalError) -> bool:
    text = str(error.orig).lower()
    return "database is locked" in text or "deadlock" in text or "could not serialize" in text
