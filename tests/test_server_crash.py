"""Crash: SIGKILL a real `babblelab serve` mid-traffic, restart it, and check the log.

No acknowledged event may be lost, none duplicated, and every session must resume with
the robot state an uninterrupted run would have (checked against the real engine fed
the same gives).
"""

from __future__ import annotations

import json
import time

import httpx

from babblelab.session import Session
from babblelab.store import open_store, repo
from babblelab.store.db import session_factory
from babblelab.study import parse_study
from server_helpers import (  # noqa: F401  (db_url is a fixture)
    CheckedThread,
    ServerProcess,
    bearer,
    create_admin,
    create_study,
    db_url,
    stored_events,
    study_toml,
)

SESSIONS = 4
OBJECTS = ("cookie", "drink", "teddy")
MAX_ITERATIONS = 200
TOML = study_toml(rule="max_iterations", max_iterations=MAX_ITERATIONS)


def choice(session_number: int, iteration: int) -> str:
    return OBJECTS[(session_number * 7 + iteration * 3 + iteration // 2) % 3]


class Driver(CheckedThread):
    """One participant giving as fast as the server answers, until the server dies."""

    def __init__(self, base: str, token: str, number: int):
        super().__init__(target=self._give_until_killed, name=f"participant {number}")
        self.base, self.token, self.number = base, token, number
        self.acked: dict[int, dict] = {}  # iteration -> outcome the server acknowledged
        self.sent: dict[int, str] = {}  # iteration -> object, acknowledged or in flight
        self.cut_off = False  # the kill, not the session's end, stopped this participant

    def _give_until_killed(self) -> None:
        with httpx.Client(base_url=self.base, headers=bearer(self.token), timeout=10) as client:
            iteration = client.get("/api/session").json()["iteration"]
            while True:
                obj = choice(self.number, iteration)
                self.sent[iteration] = obj
                try:
                    response = client.post("/api/session/give", json={"iteration": iteration, "object": obj})
                except httpx.HTTPError:
                    self.cut_off = True
                    return  # killed: this give may or may not have been committed
                assert response.status_code == 200, response.text
                self.acked[iteration] = response.json()
                if self.acked[iteration]["next"] is None:
                    return  # a fast participant can finish before the kill; others are still mid-traffic
                iteration += 1


def _reference(url: str, session_id: str, objects: list[str]) -> Session:
    """The real engine, fed the same gives without any crash."""
    engine = open_store(url)
    try:
        with session_factory(engine)() as db, db.begin():
            row = repo.session_by_id(db, session_id)
    finally:
        engine.dispose()
    session = Session.start(parse_study(TOML), condition=row.condition, seed=row.seed, session_index=row.session_index)
    session.consent()
    for obj in objects:
        session.give(obj)
    return session


def test_sigkill_loses_nothing_acknowledged_and_resumes_identically(db_url, tmp_path):
    create_study(db_url, TOML)
    username, password = create_admin(db_url)
    first = ServerProcess(db_url, tmp_path).start()
    try:
        joined = [httpx.post(f"{first.base}/api/studies/srv/join", timeout=30).json() for _ in range(SESSIONS)]
        for body in joined:
            httpx.post(f"{first.base}/api/session/consent", headers=bearer(body["session_token"]), json={}, timeout=30)
        drivers = [Driver(first.base, body["session_token"], n) for n, body in enumerate(joined)]
        for driver in drivers:
            driver.start()
        deadline = time.monotonic() + 60
        while (min(len(d.acked) for d in drivers) < 5 and not any(d.error for d in drivers)
               and time.monotonic() < deadline):
            time.sleep(0.05)
        first.kill()  # mid-traffic
        for driver in drivers:
            driver.finish(timeout=15)  # a refused give fails the test here
    finally:
        first.kill()
    assert all(len(d.acked) >= 5 for d in drivers), "the drivers made too little progress before the kill"
    assert any(d.cut_off for d in drivers), "every session ended before the kill: nothing was cut mid-traffic"

    second = ServerProcess(db_url, tmp_path).start()
    try:
        with httpx.Client(base_url=second.base, timeout=10) as client:
            admin = bearer(client.post("/api/admin/login", json={"username": username, "password": password}).json()["token"])
            for body, driver in zip(joined, drivers):
                _check_session(client, admin, db_url, body, driver)
    finally:
        second.stop()


def _check_session(client: httpx.Client, admin: dict, url: str, body: dict, driver: Driver) -> None:
    headers = bearer(body["session_token"])
    session_id = body["session_id"]
    state = client.get("/api/session", headers=headers).json()
    events = stored_events(url, session_id)
    assert [seq for seq, _, _ in events] == list(range(len(events))), "seqs must be dense and unique"
    done = [kind for _, kind, _ in events].count("outcome")  # iterations the log holds
    acked = max(driver.acked)
    assert done in (acked, acked + 1), f"{session_id}: acknowledged {acked} trials, the log holds {done}"
    ended = state["prompt"] is None
    assert ended == (done == MAX_ITERATIONS) and state["iteration"] == (done if ended else done + 1)

    for iteration, outcome in driver.acked.items():  # nothing acknowledged was lost or changed
        resent = client.post("/api/session/give", headers=headers,
                             json={"iteration": iteration, "object": driver.sent[iteration]})
        assert resent.json() == outcome
    assert stored_events(url, session_id) == events  # …and the resends applied nothing

    objects = [driver.sent[i] for i in range(1, done + 1)]
    reference = _reference(url, session_id, objects)
    assert [(e.seq, e.type, json.loads(json.dumps(e.data))) for e in reference.events] == events
    detail = client.get(f"/api/admin/sessions/{session_id}", headers=admin).json()
    assert detail["robot_digest"] == reference.robot_digest()
    if ended:  # it finished before the kill: nothing is left to carry on with
        return
    assert state["prompt"] == {"iteration": reference.prompt.iteration, "word": reference.prompt.word,
                               "audio_url": f"/api/audio/word/{reference.prompt.word}.wav",
                               "spoken_by_robot": False}  # no robot body on this server

    for iteration in range(done + 1, min(done + 4, MAX_ITERATIONS + 1)):  # it carries on as the uninterrupted robot
        obj = choice(99, iteration)
        outcome = client.post("/api/session/give", headers=headers, json={"iteration": iteration, "object": obj}).json()
        expected = reference.give(obj)
        next_word = outcome["next"]["word"] if outcome["next"] else None
        assert (outcome["reward"], outcome["expression"], next_word) == (
            expected.reward, expected.expression, expected.next.word if expected.next else None)
    assert client.get(f"/api/admin/sessions/{session_id}", headers=admin).json()["robot_digest"] == reference.robot_digest()
