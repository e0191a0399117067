"""Sessions nobody finishes: after ``[end] abandon_after_minutes`` without activity the server ends
them as abandoned (a ``session_ended`` event in the log), so dropouts stop counting as running."""

from __future__ import annotations

import csv
import time
from datetime import timedelta
from pathlib import Path

from babblelab.server.app import create_app
from babblelab.session import Event, Session
from babblelab.store import open_store
from babblelab.store.export import export_study
from babblelab.store.models import utcnow
from babblelab.study import parse_study
from babblelab.tables import load
from server_helpers import (  # noqa: F401 (db_url is a fixture)
    CheckedThread,
    app_client,
    bearer,
    create_admin,
    create_study,
    db_url,
    join,
    right_object,
    stored_events,
    study_toml,
)


def logged_in(client) -> dict:
    return bearer(client.post("/api/admin/login", json={"username": "alice", "password": "correct horse battery"})
                  .json()["token"])


def give_once(client, token: str, session_id: str) -> None:
    obj = right_object(stored_events(client.db_url, session_id))
    assert client.post("/api/session/give", headers=bearer(token), json={"iteration": 1, "object": obj}).status_code == 200


def test_an_idle_session_is_ended_as_abandoned_everywhere(db_url: str, tmp_path: Path) -> None:
    create_study(db_url)
    create_admin(db_url)
    with app_client(db_url, tmp_path / "audio", abandon_sweep_seconds=None) as client:
        service = client.app.state.service
        token, session_id = join(client, consent=True)
        give_once(client, token, session_id)
        busy_token, busy_id = join(client, consent=True)  # a second participant, still at it
        give_once(client, busy_token, busy_id)

        assert service.abandon_idle() == []
        age(client.db_url, session_id, minutes=29)
        assert service.abandon_idle() == []  # the default is 30 minutes
        age(client.db_url, session_id, minutes=2)
        events = stored_events(client.db_url, session_id)
        assert service.abandon_idle() == [session_id]  # not the busy one: its last activity is recent
        after = stored_events(client.db_url, session_id)
        assert after[:-1] == events and after[-1][1:] == ("session_ended", {"iteration": 1, "reason": "abandoned"})
        assert stored_events(client.db_url, busy_id)[-1][1] != "session_ended"
        assert service.abandon_idle(utcnow() + timedelta(minutes=31)) == [busy_id]  # and it, once idle
        assert service.abandon_idle(utcnow() + timedelta(hours=3)) == []  # never twice

        # The participant who comes back finds the session over; nothing is added.
        state = client.get("/api/session", headers=bearer(token)).json()
        assert state["phase"] == "done" and state["prompt"] is None and state["completion_code"] is None
        assert client.post("/api/session/give", headers=bearer(token),
                           json={"iteration": 2, "object": "cookie"}).status_code == 409
        assert client.post("/api/session/questionnaire", headers=bearer(token), json={
            "sam": {"valence": 3, "arousal": 3, "dominance": 3}}).status_code == 409
        assert stored_events(client.db_url, session_id) == after
        client.app.state.service.cache.clear()  # replayed from the log: the same
        assert client.get("/api/session", headers=bearer(token)).json() == state

        admin = logged_in(client)
        sessions = {s["session_id"]: s for s in client.get("/api/admin/studies/srv/sessions", headers=admin).json()}
        assert sessions[session_id]["status"] == "abandoned" and sessions[session_id]["ended_at"] is not None
        studies = client.get("/api/admin/dashboard/studies", headers=admin).json()
        srv = next(s for s in studies if s["slug"] == "srv")
        assert srv["running"] == 0 and srv["finished"] == 2
        live = client.get(f"/api/admin/dashboard/sessions/{session_id}/live", headers=admin).json()
        assert live["ended"] is True and live["end_reason"] == "abandoned"

    engine = open_store(db_url)
    try:
        export_study(engine, "srv", tmp_path / "export")
    finally:
        engine.dispose()
    rows = {r["session"]: r for r in csv.DictReader((tmp_path / "export" / "data" / "study-srv_description-sessions_data.csv").open(newline=""))}
    assert rows[session_id]["end_reason"] == "abandoned" and rows[session_id]["ended_at"] != ""
    assert rows[session_id]["censored"] == "true" and rows[session_id]["converged"] == "false"
    data = load.load_folder(tmp_path / "export")
    kept = data.sessions.set_index("session")
    assert bool(kept.loc[session_id, "censored"]) and not bool(kept.loc[session_id, "converged"])


def age(url: str, session_id: str, minutes: float) -> None:
    """Move a session's stored times ``minutes`` into the past, as if its participant left then."""
    from sqlalchemy import select

    from babblelab.store.db import session_factory
    from babblelab.store.models import EventRow, SessionRow

    engine = open_store(url)
    try:
        with session_factory(engine)() as db, db.begin():
            shift = timedelta(minutes=minutes)
            for row in db.scalars(select(EventRow).where(EventRow.session_id == session_id)):
                row.at = row.at - shift
            session = db.get(SessionRow, session_id)
            session.created_at = session.created_at - shift
    finally:
        engine.dispose()


def test_the_study_sets_the_idle_time(db_url: str, tmp_path: Path) -> None:
    toml = study_toml(abandon_after_minutes=5)
    assert parse_study(toml).end.abandon_after_minutes == 5
    create_study(db_url, toml)
    with app_client(db_url, tmp_path / "audio", abandon_sweep_seconds=None) as client:
        _, session_id = join(client, consent=True)
        service = client.app.state.service
        assert service.abandon_idle(utcnow() + timedelta(minutes=4)) == []
        assert service.abandon_idle(utcnow() + timedelta(minutes=6)) == [session_id]


def test_the_default_keeps_old_study_fingerprints() -> None:
    assert parse_study(study_toml()).fingerprint() != parse_study(study_toml(abandon_after_minutes=5)).fingerprint()
    assert parse_study(study_toml()).fingerprint() == parse_study(study_toml(abandon_after_minutes=30)).fingerprint()


def test_a_replayed_abandoned_session_rebuilds_the_same_robot() -> None:
    study = parse_study(study_toml())
    live = Session.start(study, "dot", seed=2, session_index=0)
    live.consent()
    live.give("cookie", live.prompt.iteration)
    live.abandon()
    replayed = Session.replay(study, [Event(e.seq, e.type, e.data) for e in live.events])
    assert replayed.ended and replayed.end_reason == "abandoned"
    assert replayed.robot_digest() == live.robot_digest() and replayed.events == live.events


def test_two_servers_sweeping_at_once_end_a_session_once(db_url: str, tmp_path: Path) -> None:
    create_study(db_url)
    with app_client(db_url, tmp_path / "audio", abandon_sweep_seconds=None) as client:
        _, session_id = join(client, consent=True)
        other = create_app(db_url, audio_dir=tmp_path / "audio", abandon_sweep_seconds=None)
        later = utcnow() + timedelta(hours=1)
        results: list[list[str]] = []
        sweeps = [CheckedThread(target=lambda s=s: results.append(s.abandon_idle(later)))
                  for s in (client.app.state.service, other.state.service) * 2]
        for sweep in sweeps:
            sweep.start()
        for sweep in sweeps:
            sweep.finish()
        other.state.engine.dispose()
        assert sorted(session for swept in results for session in swept) == [session_id]
        kinds = [kind for _, kind, _ in stored_events(db_url, session_id)]
        assert kinds.count("session_ended") == 1


def test_the_running_server_sweeps_by_itself(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'sweep.sqlite'}"
    create_study(url, study_toml(abandon_after_minutes=0.01))  # 0.6 s
    with app_client(url, tmp_path / "audio", abandon_sweep_seconds=0.2) as client:
        token, session_id = join(client, consent=True)
        deadline = time.monotonic() + 20
        while stored_events(url, session_id)[-1][1] != "session_ended" and time.monotonic() < deadline:
            time.sleep(0.2)
        assert stored_events(url, session_id)[-1][2] == {"iteration": 0, "reason": "abandoned"}
        assert client.get("/api/session", headers=bearer(token)).json()["phase"] == "done"
