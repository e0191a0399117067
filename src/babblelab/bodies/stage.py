"""A robot body in a live study: it plays what the browser shows, when the browser shows it.

The server hands the stage each outcome's expression and each new babble as it replies to
the participant; one worker thread plays them on the body in order, so no request waits for
a motion. The session never depends on the robot: when the body stops answering, the
browser goes on alone, and the stage tells the server (``on_status``) so that the session's
log records it; it tries the body again, at most every RECONNECT_S, when there is something
to play. Each session's log gets the body's status at its first cue and at every change.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from babblelab.bodies.protocol import Body, BodyLost
from babblelab.bodies.registry import BodySpec, open_body
from babblelab.bodies.speech import SpeechError, speak_word
from babblelab.bodies.trajectory import best_lag

log = logging.getLogger("babblelab.bodies")
RECONNECT_S = 5.0
QUEUE_LIMIT = 32  # cues of every session together; beyond it the oldest waiting cue is dropped

StatusCallback = Callable[[str, bool, str], None]  # (session token, connected, detail)


@dataclass(frozen=True)
class Cue:
    token: str  # the participant's session token: to record the body's status in that session's log
    kind: str  # "expression", "word", or "connect" (open the body, for no session)
    what: str


class BodyStage:
    def __init__(self, spec: BodySpec, on_status: StatusCallback, opener: Callable[[], Body] | None = None):
        self.spec = spec
        self._open = opener or (lambda: open_body(spec))
        self._on_status = on_status
        self._body: Body | None = None
        self._last_try = float("-inf")
        self.reconnect_s = RECONNECT_S
        self._error = "not connected yet"
        self._told: dict[str, bool] = {}  # session token -> the status its log last recorded
        self._said: dict[str, str] = {}  # session token -> the prompt whose word was said last
        self._cues: queue.Queue[Cue | None] = queue.Queue(QUEUE_LIMIT)
        self._worker = threading.Thread(target=self._run, name="body-stage", daemon=True)
        self._worker.start()

    # What the server calls ------------------------------------------------------------------

    def connect(self) -> Body | None:
        """Open the body now (at server start); None and a warning if it cannot be reached."""
        self._reconnect(force=True)
        return self._body

    def reach(self) -> None:
        """Open the body soon, in the stage's own thread (a study's robot, as the server loads the study)."""
        self._put(Cue("", "connect", ""))

    @property
    def speaks(self) -> bool:
        """Whether the body, as connected now, says the words (else the browser does)."""
        body = self._body
        return body is not None and body.has_speaker

    @property
    def last_error(self) -> str:
        return self._error

    def show(self, token: str, expression: str) -> None:
        self._put(Cue(token, "expression", expression))

    def babble(self, token: str, prompt: str, word: str) -> None:
        """Say the word of ``prompt`` ("trial 3", "probe 1") once, however often the state is read
        again (every reload)."""
        if self._said.get(token) == prompt:
            return
        self._said[token] = prompt
        self._put(Cue(token, "word", word))

    def close(self) -> None:
        self._cues.put(None)
        self._worker.join(timeout=10.0)
        if self._body is not None:
            self._body.close()

    def wait_idle(self, timeout: float) -> bool:
        """True once every cue given so far is played (tests and shutdown)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self._cues.unfinished_tasks == 0:
                return True
            time.sleep(0.02)
        return False

    # The worker -------------------------------------------------------------------------------

    def _put(self, cue: Cue) -> None:
        while True:
            try:
                self._cues.put_nowait(cue)
                return
            except queue.Full:  # a robot far behind the browser: its oldest cue is stale anyway
                try:
                    self._cues.get_nowait()
                    self._cues.task_done()
                except queue.Empty:
                    pass

    def _run(self) -> None:
        while (cue := self._cues.get()) is not None:
            try:
                self._play(cue)
            except Exception:  # a bug in a body must not stop the stage, nor the session
                log.exception("body %s failed on %s %s", self.spec.name, cue.kind, cue.what)
            finally:
                self._cues.task_done()
        self._cues.task_done()

    def _play(self, cue: Cue) -> None:
        if cue.kind == "connect":  # no session asked: nobody's log to tell
            self._body or self._reconnect(force=True)
            return
        body = self._body or self._reconnect()
        if body is not None:
            try:
                if cue.kind == "expression":
                    done = body.play(cue.what)
                    if done.measured is not None:
                        lag, rms = best_lag(done.commanded, done.measured)
                        log.info("%s played %s: %.1f° RMS from its targets, %.2f s late", body.name, cue.what, rms, lag)
                else:
                    said = body.say(cue.what, speak_word(cue.what))
                    log.info("%s said %r (%.2f s%s)", body.name, said.word, said.seconds,
                             "" if said.on_body else ", left to the browser")
            except BodyLost as lost:
                self._lose(str(lost))
            except SpeechError as error:
                log.warning("the word %r could not be spoken: %s", cue.what, error)
        self._tell(cue, self._body is not None)

    def _reconnect(self, force: bool = False) -> Body | None:
        if not force and time.monotonic() - self._last_try < self.reconnect_s:
            return None
        self._last_try = time.monotonic()
        body = None
        try:
            body = self._open()
            if body.sends_telemetry():
                raise BodyLost("its daemon sends telemetry; a study uses it only with telemetry off")
        except BodyLost as lost:
            if body is not None:
                body.close()
            self._lose(str(lost))
            return None
        self._body = body
        log.info("body %s connected", self.spec)
        return body

    def _lose(self, detail: str) -> None:
        if self._body is not None:
            self._body.close()
            self._body = None
        if detail != self._error:
            log.warning("body %s: %s; the session goes on in the browser", self.spec, detail)
        self._error = detail

    def _tell(self, cue: Cue, connected: bool) -> None:
        if self._told.get(cue.token) == connected:
            return
        detail = f"{self.spec.name} connected" if connected else self._error
        try:
            self._on_status(cue.token, connected, detail)
            self._told[cue.token] = connected
        except Exception:  # the token may have been replaced (a resume): that session is told at its next cue
            log.warning("could not record the body's status in a session's log", exc_info=True)
