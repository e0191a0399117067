"""The dashboard API: admin-only, views built from the replayed session, plots, server-sent events.

JSON views run in-process on the real app and database; the event stream runs against a real
``babblelab serve`` process, since a stream needs a real connection to be closed.
"""

from __future__ import annotations

import json
import time

import httpx
import pytest

from babblelab.server.dashboard import HEARTBEAT_SECONDS
from server_helpers import (  # noqa: F401  (db_url is a fixture)
    ServerProcess,
    admin_client,
    app_client,
    bearer,
    create_admin,
    create_study,
    db_url,
    join,
    right_object,
    stored_events,
    wrong_object,
)

ANSWERS = {"sam": {"valence": 4, "arousal": 2, "dominance": 5},
           "likert": {"reaction_wanted": 5, "visual_wanted": 4, "audible_wanted": 3, "response_unwanted": 2,
                      "appearance": 1},
           "comments": ""}
ROUTES = ["/api/admin/dashboard/studies", "/api/admin/dashboard/studies/srv/sessions",
          "/api/admin/dashboard/studies/srv/plots", "/api/admin/dashboard/sessions/{sid}/live",
          "/api/admin/dashboard/stream"]


@pytest.fixture
def client(admin_client):
    return admin_client


def login(client) -> str:
    response = client.post("/api/admin/login", json={"username": "alice", "password": "correct horse battery"})
    assert response.status_code == 200
    return response.json()["token"]


def participant(client) -> tuple[str, str]:
    return join(client, consent=True)


def give(client, token: str, session_id: str, right: bool = True) -> dict:
    events = stored_events(client.db_url, session_id)
    pending = [d for _, kind, d in events if kind == "need_expressed"][-1]["iteration"]
    chosen = right_object(events) if right else wrong_object(events)
    response = client.post("/api/session/give", headers=bearer(token), json={"iteration": pending, "object": chosen})
    assert response.status_code == 200, response.text
    return response.json()


def test_every_dashboard_route_refuses_anonymous_and_participant_tokens(client):
    token, session_id = participant(client)
    routes = [r.format(sid=session_id) for r in ROUTES if "stream" not in r]
    for route in routes:
        assert client.get(route).status_code == 401, route
        assert client.get(route, headers=bearer(token)).status_code == 401, route
        assert client.get(route, headers=bearer("not-a-token")).status_code == 401, route
    client.cookies.set("babblelab_admin", token, path="/api/admin")  # a participant token as the cookie
    assert client.get(routes[0]).status_code == 401
    client.cookies.clear()
    # The stream refuses before it starts streaming (a 401, not an endless body).
    assert client.get("/api/admin/dashboard/stream", headers=bearer(token)).status_code == 401
    admin = login(client)  # also sets the HttpOnly cookie, which the page relies on
    for route in routes:
        assert client.get(route).status_code == 200, route
        assert client.get(route, headers=bearer(admin)).status_code == 200, route
    client.post("/api/admin/logout")
    assert client.get(routes[0], headers=bearer(admin)).status_code == 401  # a revoked token is refused


def test_views_follow_the_session_and_plots_count_only_finished_sessions(client):
    admin = bearer(login(client))
    token, session_id = participant(client)
    live = client.get(f"/api/admin/dashboard/sessions/{session_id}/live", headers=admin).json()
    assert live["iteration"] == 0 and live["prompt"]["iteration"] == 1 and live["mar"] == []
    need, word = live["prompt"]["need"], live["prompt"]["word"]
    assert len(live["levels"]) == 3 and live["needs"] == ["hunger", "thirst", "curiosity"]
    assert all(v == 0 for row in live["q"] for v in row)

    reply = give(client, token, session_id, right=True)
    live = client.get(f"/api/admin/dashboard/sessions/{session_id}/live", headers=admin).json()
    assert live["iteration"] == 1 and live["mar"] == [1.0] and live["prompt"]["iteration"] == 2
    # Q is needs x vocabulary: the rewarded (need, word) cell moved by alpha (0.3) towards +1.
    assert [len(row) for row in live["q"]] == [len(live["vocabulary"])] * 3
    assert live["q"][live["needs"].index(need)][live["vocabulary"].index(word)] == pytest.approx(0.3)
    assert sum(abs(v) for row in live["q"] for v in row) == pytest.approx(0.3)
    assert live["expressions"][0] == {"iteration": 1, "need": need, "word": word,
                                      "object": live["expressions"][0]["object"], "reward": 1,
                                      "expression": reply["expression"]}

    listed = client.get("/api/admin/dashboard/studies/srv/sessions", headers=admin).json()["sessions"]
    assert [(s["session_id"], s["iteration"], s["finished"], s["feedback"] in ("dot", "nondot")) for s in listed] == [
        (session_id, 1, False, True)]
    plots = client.get("/api/admin/dashboard/studies/srv/plots", headers=admin).json()
    assert plots["sessions"] == 0 and plots["running_excluded"] == 1 and plots["fig3"] == {}

    while not give(client, token, session_id, right=True)["ended"]:
        pass
    client.post("/api/session/questionnaire", headers=bearer(token), json=ANSWERS)
    live = client.get(f"/api/admin/dashboard/sessions/{session_id}/live", headers=admin).json()
    assert live["ended"] and live["end_reason"] == "converged" and live["prompt"] is None
    plots = client.get("/api/admin/dashboard/studies/srv/plots", headers=admin).json()
    condition = listed[0]["condition"]
    assert plots["sessions"] == 1 and list(plots["fig3"]) == [condition]
    assert plots["fig3"][condition]["mean"] == live["mar"] and plots["fig3"][condition]["sd"][0] is None
    assert plots["fig4"][condition]["valence"] == {"n": 1, "mean": 4.0, "sd": None, "se": None}
    assert plots["fig4"]["pooled"]["dominance"]["mean"] == 5.0
    studies = client.get("/api/admin/dashboard/studies", headers=admin).json()
    assert [(s["slug"], s["sessions"], s["finished"], s["running"]) for s in studies] == [("srv", 1, 1, 0)]


def test_a_watched_session_is_caught_up_to_the_same_view_as_a_fresh_replay(db_url, tmp_path):
    create_study(db_url)
    create_admin(db_url)
    with app_client(db_url, tmp_path / "audio") as watcher, app_client(db_url, tmp_path / "audio") as fresh:
        token, session_id = participant(watcher)
        route = f"/api/admin/dashboard/sessions/{session_id}/live"
        watched = bearer(login(watcher))
        watcher.get(route, headers=watched)
        for right in (True, False, True, True):
            give(watcher, token, session_id, right=right)
            caught_up = watcher.get(route, headers=watched).json()  # folds in only the new events
        replayed = fresh.get(route, headers=bearer(login(fresh))).json()  # another process: from the start
    assert caught_up["iteration"] == 4
    assert caught_up == replayed


def test_bad_dashboard_requests_get_clear_4xx(client):
    admin = bearer(login(client))
    assert client.get("/api/admin/dashboard/sessions/S-nope/live", headers=admin).status_code == 404
    assert client.get("/api/admin/dashboard/studies/nope/sessions", headers=admin).status_code == 404
    assert client.get("/api/admin/dashboard/studies/nope/plots", headers=admin).status_code == 404
    assert client.get("/api/admin/dashboard/stream?since=-1", headers=admin).status_code == 422
    assert client.get("/api/admin/dashboard/stream", headers={**admin, "Last-Event-ID": "x"}).status_code == 422
    assert client.get("/api/admin/dashboard/studies/srv/plots?include_pilot=maybe", headers=admin).status_code == 422


# How long a stream may stay silent: past the heartbeat, and well past the seconds of polls a
# loaded machine takes to notice a logout (nothing is sent meanwhile). It bounds a hang only.
STREAM_WAIT_S = 2 * HEARTBEAT_SECONDS


def read_events(lines, want, timeout: float = STREAM_WAIT_S) -> list[dict]:
    """Server-sent events read off a stream's line iterator until ``want(events)`` holds."""
    events, current, deadline = [], {}, time.monotonic() + timeout
    for line in lines:
        if line.startswith(("id:", "event:", "data:")):
            key, _, value = line.partition(":")
            current[key] = value.strip()
        elif line == "" and current:
            events.append({**current, "data": json.loads(current.get("data", "null"))})
            current = {}
            if want(events):
                return events
        assert time.monotonic() < deadline, f"no such event in time; got {events}"
    raise AssertionError(f"stream closed; got {events}")


def test_stream_names_changed_sessions_and_resumes_from_last_event_id(db_url, tmp_path):
    url = db_url
    create_study(url)
    create_admin(url)
    server = ServerProcess(url, tmp_path).start()
    try:
        with httpx.Client(base_url=server.base, timeout=STREAM_WAIT_S) as http:
            admin = bearer(http.post("/api/admin/login", json={"username": "alice",
                                                               "password": "correct horse battery"}).json()["token"])
            with http.stream("GET", "/api/admin/dashboard/stream", headers=admin) as stream:
                assert stream.headers["content-type"].startswith("text/event-stream")
                lines = stream.iter_lines()
                hello = read_events(lines, lambda e: e)[0]
                assert hello["event"] == "hello"
                body = http.post("/api/studies/srv/join").json()
                changes = read_events(lines, lambda e: any(x.get("event") == "change" for x in e))[-1]
            change = changes["data"]["changes"][0]
            assert change["session_id"] == body["session_id"] and change["study"] == "srv"
            assert change["finished"] is False and int(changes["id"]) == changes["data"]["last_event_id"]
            # Reconnecting with the hello's id replays what happened since, at once.
            with http.stream("GET", "/api/admin/dashboard/stream",
                             headers={**admin, "Last-Event-ID": hello["id"]}) as again:
                replay = read_events(again.iter_lines(), lambda e: any(x.get("event") == "change" for x in e))[-1]
            assert [c["session_id"] for c in replay["data"]["changes"]] == [body["session_id"]]
            # Logging out ends an open stream too (checked every RECHECK_LOGIN_SECONDS).
            with http.stream("GET", "/api/admin/dashboard/stream", headers=admin) as doomed:
                lines = doomed.iter_lines()
                read_events(lines, lambda e: e)
                assert http.post("/api/admin/logout", headers=admin).status_code == 204
                ended = read_events(lines, lambda e: e[-1]["event"] == "logout")
                assert ended[-1]["event"] == "logout" and list(lines) == []  # and the body ends
            admin = bearer(http.post("/api/admin/login", json={"username": "alice",
                                                               "password": "correct horse battery"}).json()["token"])
            assert "babblelab_admin" in http.cookies  # the login cookie, which the page's EventSource uses
            with httpx.stream("GET", f"{server.base}/api/admin/dashboard/stream", timeout=10) as anonymous:
                assert anonymous.status_code == 401
    finally:
        server.stop()


def test_watcher_catches_an_event_committed_late_with_a_lower_id(client):
    """PostgreSQL may commit id 105 after the stream has seen id 110; the look-back finds it."""
    from sqlalchemy import func, select

    from babblelab.server.dashboard import ChangeWatcher
    from babblelab.store import open_store
    from babblelab.store.db import session_factory
    from babblelab.store.models import EventRow

    _token, session_id = participant(client)
    engine = open_store(client.db_url)
    try:
        with session_factory(engine)() as db, db.begin():
            newest = db.scalar(select(func.max(EventRow.id)))
            last = db.scalar(select(func.max(EventRow.seq)).where(EventRow.session_id == session_id))
            watcher = ChangeWatcher(cursor=newest + 10)  # the page has seen ids up to newest + 10
            assert watcher.poll(db) == []
            db.add(EventRow(id=newest + 5, session_id=session_id, seq=last + 1, type="late", data={}))
        with session_factory(engine)() as db, db.begin():
            changes = watcher.poll(db)
            assert [(c["session_id"], c["last_seq"]) for c in changes] == [(session_id, last + 1)]
            assert watcher.poll(db) == []  # reported once
    finally:
        engine.dispose()
