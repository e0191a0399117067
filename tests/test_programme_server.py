"""A 3-session training programme over the API, on SQLite and PostgreSQL.

Days pass by moving the participant's stored session times back: the schedule is computed
from them and the real clock, so the test changes nothing the server itself keeps.
"""

from __future__ import annotations

import csv
from datetime import timedelta

import pytest

import psychds_rules
from babblelab.analysis.programme import by_session
from babblelab.dataset import find_table
from babblelab.store import open_store, repo
from babblelab.store.export import export_study
from babblelab.store.models import utcnow
from babblelab.study.schedule import local_day
from babblelab.tables.db_source import study_tables
from server_helpers import (  # noqa: F401  (db_url is a fixture)
    app_client,
    bearer,
    create_admin,
    create_study,
    days_pass,
    db_url,
    right_object,
    row_counts,
    stored_events,
    wrong_object,
)

# Their programme days are counted on the real clock.
pytestmark = pytest.mark.usefixtures("clear_of_midnight")

PROGRAMME_TOML = """
slug = "prog"
title = "Programme test"
seed = 3

[end]
rule = "max_iterations"
max_iterations = 6

[questionnaires]
sam = false
likert = false
comments = false

[programme]
sessions = 3
every_days = 2
window_days = 1
robot = "{robot}"
"""


@pytest.fixture
def programme(request, db_url, tmp_path):
    """An app with the programme study (robot persistent unless parametrised) and a logged-in admin."""
    robot = getattr(request, "param", "persistent")
    toml = PROGRAMME_TOML.format(robot=robot)
    create_study(db_url, toml)
    username, password = create_admin(db_url)
    with app_client(db_url, tmp_path / "audio") as client:
        token = client.post("/api/admin/login", json={"username": username, "password": password}).json()["token"]
        client.admin = bearer(token)
        client.toml = toml
        client.robot = robot
        client.out = tmp_path / "export"
        yield client


def _cli_json(client, *arguments: str) -> dict:
    import contextlib
    import io
    import json

    from babblelab.cli import main

    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(list(arguments)) == 0
    return json.loads(printed.getvalue())


def _invite(client) -> dict:
    reply = client.post("/api/admin/studies/prog/invites", headers=client.admin, json={"count": 1})
    assert reply.status_code == 200, reply.text
    return reply.json()["invites"][0]


def _join(client, code: str) -> dict:
    reply = client.post("/api/studies/prog/join", json={"invite": code})
    assert reply.status_code == 200, reply.text
    return reply.json()


def _play(client, joined: dict, wrong_every: int = 3) -> dict:
    """Consent and give objects (a wrong one every ``wrong_every``-th trial) until the trials end."""
    headers = bearer(joined["session_token"])
    client.post("/api/session/consent", headers=headers, json={})
    state = client.get("/api/session", headers=headers).json()
    while state["phase"] == "trial":
        events = _events(client, joined["session_id"])
        iteration = state["prompt"]["iteration"]
        pick = wrong_object if iteration % wrong_every == 0 else right_object
        reply = client.post("/api/session/give", headers=headers,
                            json={"iteration": iteration, "object": pick(events, client.toml)})
        assert reply.status_code == 200, reply.text
        state = client.get("/api/session", headers=headers).json()
    return state


def _events(client, session_id: str) -> list[tuple[int, str, dict]]:
    """The stored log, read through the app's own engine (cheaper than opening the store per give)."""
    with client.app.state.service.read() as db, db.begin():
        return [(e.seq, e.type, e.data) for e in repo.events_of(db, session_id)]


def _robot(client, session_id: str) -> dict:
    reply = client.get(f"/api/admin/sessions/{session_id}", headers=client.admin)
    assert reply.status_code == 200, reply.text
    return reply.json()["robot"]


@pytest.mark.parametrize("programme", ["persistent", "fresh"], indirect=True)
def test_three_sessions_with_an_early_return_and_a_missed_one(programme):
    client = programme
    invite = _invite(client)
    today = local_day(utcnow(), "UTC")

    first = _join(client, invite["code"])
    assert first["programme"] == {"session": 1, "of": 3, "status": "due", "due": today.isoformat(),
                                  "next_due": (today + timedelta(days=2)).isoformat(),
                                  "calendar_url": "/api/session/calendar.ics", "language": "en"}
    state = _play(client, first)
    assert state["phase"] == "done"
    assert state["programme"]["status"] == "done"
    assert state["programme"]["next_due"] == (today + timedelta(days=2)).isoformat()

    before = row_counts(client.db_url)
    early = _join(client, invite["code"])  # the next day comes too soon
    assert early["session_token"] is None and early["session_id"] is None
    assert early["programme"]["session"] == 2 and early["programme"]["status"] == "not_yet"
    assert early["programme"]["next_due"] == (today + timedelta(days=2)).isoformat()
    assert row_counts(client.db_url) == before  # nothing recorded

    days_pass(client.db_url, invite["participant"], 2)
    second = _join(client, invite["code"])
    assert second["programme"]["session"] == 2 and second["programme"]["status"] == "due"
    end_of_first, start_of_second = _robot(client, first["session_id"]), _robot(client, second["session_id"])
    assert any(value != 0 for values in end_of_first["q"].values() for value in values)
    if client.robot == "persistent":
        assert start_of_second["q"] == end_of_first["q"]
        assert start_of_second["vocabulary"] == end_of_first["vocabulary"]
    else:
        assert all(value == 0 for values in start_of_second["q"].values() for value in values)
    _play(client, second)

    client.app.state.service.cache.clear()  # the robot is rebuilt from the logs alone
    rebuilt = client.get("/api/session", headers=bearer(second["session_token"]))
    assert rebuilt.status_code == 200 and rebuilt.json()["programme"]["status"] == "done"

    days_pass(client.db_url, invite["participant"], 4)  # session 3 was due 2 days ago; its window has closed
    over = _join(client, invite["code"])
    assert over["session_token"] is None
    assert over["programme"]["session"] == 3 and over["programme"]["status"] == "missed"
    assert over["programme"]["next_due"] is None

    expected = {"participant": invite["participant"], "planned": 3, "done": 2, "done_late": 0, "missed": 1,
                "pending": 0, "adherence": 2 / 3, "current_session": None, "next_due": None}
    printed = _cli_json(client, "programme", "adherence", "prog", "--db", client.db_url, "--json")
    served = client.get("/api/admin/studies/prog/adherence", headers=client.admin).json()
    for summary in (printed, served):
        assert summary["adherence"] == 2 / 3 and summary["sessions"] == 3
        assert {k: summary["participants"][0][k] for k in expected} == expected
    engine = open_store(client.db_url)
    export_study(engine, "prog", client.out)
    engine.dispose()
    with find_table(client.out, "adherence").open(newline="") as file:
        exported = list(csv.DictReader(file))
    assert [(r["participant"], r["done"], r["missed"], r["adherence"]) for r in exported] == [
        (invite["participant"], "2", "1", str(2 / 3))]
    found = psychds_rules.validate(client.out)
    assert not found.errors, found.errors
    with find_table(client.out, "sessions").open(newline="") as file:
        assert sorted(r["programme_session"] for r in csv.DictReader(file)) == ["1", "2"]

    engine = open_store(client.db_url)
    per_session = by_session(study_tables(engine, "prog").sessions)  # the analysis reads the same numbers
    engine.dispose()
    assert list(per_session["programme_session"]) == [1, 2] and list(per_session["sessions"]) == [1, 1]


def test_a_late_session_is_still_opened_within_its_window(programme):
    client = programme
    invite = _invite(client)
    _play(client, _join(client, invite["code"]))
    days_pass(client.db_url, invite["participant"], 3)  # session 2 was due yesterday; its window is open today
    late = _join(client, invite["code"])
    assert late["programme"]["session"] == 2 and late["programme"]["status"] == "late"
    state = client.get("/api/session", headers=bearer(late["session_token"])).json()
    assert state["programme"]["status"] == "late"


def test_an_unfinished_session_resumes_and_a_programme_needs_a_personal_link(programme):
    client = programme
    invite = _invite(client)
    first = _join(client, invite["code"])
    again = _join(client, invite["code"])
    assert again["session_id"] == first["session_id"] and again["programme"]["session"] == 1
    refused = client.post("/api/studies/prog/join")
    assert refused.status_code == 403 and "personal link" in refused.json()["detail"]


def test_the_persistent_robot_survives_a_restart_mid_session(programme):
    client = programme
    invite = _invite(client)
    first = _join(client, invite["code"])
    _play(client, first)
    days_pass(client.db_url, invite["participant"], 2)
    second = _join(client, invite["code"])
    headers = bearer(second["session_token"])
    client.post("/api/session/consent", headers=headers, json={})
    prompt = client.get("/api/session", headers=headers).json()["prompt"]
    events = _events(client, second["session_id"])
    client.post("/api/session/give", headers=headers,
                json={"iteration": prompt["iteration"], "object": right_object(events, client.toml)})
    digest = client.get(f"/api/admin/sessions/{second['session_id']}", headers=client.admin).json()["robot_digest"]
    client.app.state.service.cache.clear()
    state = client.get("/api/session", headers=headers)
    assert state.status_code == 200 and state.json()["iteration"] == prompt["iteration"] + 1
    assert client.get(f"/api/admin/sessions/{second['session_id']}",
                      headers=client.admin).json()["robot_digest"] == digest
    started = stored_events(client.db_url, second["session_id"])[0]
    assert started[1] == "session_started" and len(started[2]["robot_memory"]) == 32


def test_the_calendar_lists_every_planned_session_for_participant_and_clinic(programme):
    import icalendar

    client = programme
    invite = _invite(client)
    first = _join(client, invite["code"])
    _play(client, first)
    days_pass(client.db_url, invite["participant"], 1)
    start = local_day(utcnow(), "UTC") - timedelta(days=1)

    mine = client.get("/api/session/calendar.ics", headers=bearer(first["session_token"]))
    assert mine.status_code == 200, mine.text
    assert mine.headers["content-type"].startswith("text/calendar")
    clinic = client.get(f"/api/admin/participants/{invite['participant']}/calendar.ics", headers=client.admin)
    assert clinic.status_code == 200
    for body in (mine.content, clinic.content):
        lines = body.split(b"\r\n")
        assert lines[-1] == b"" and all(len(line) <= 75 and b"\n" not in line for line in lines)
        calendar = icalendar.Calendar.from_ical(body.decode("utf-8"))
        events = [c for c in calendar.walk() if c.name == "VEVENT"]
        assert [e.decoded("DTSTART") for e in events] == [start + timedelta(days=2 * k) for k in range(3)]
        assert [str(e["SUMMARY"]) for e in events] == [f"Robot session {k} of 3" for k in (1, 2, 3)]
        assert len({str(e["UID"]) for e in events}) == 3
        assert "Programme test" not in body.decode() and invite["code"] not in body.decode()

    assert client.get("/api/session/calendar.ics").status_code == 401
    assert client.get("/api/admin/participants/P-nobody/calendar.ics", headers=client.admin).status_code == 404
    client.cookies.clear()  # the login's cookie would let the next request in
    assert client.get(f"/api/admin/participants/{invite['participant']}/calendar.ics").status_code == 401


def test_a_session_ended_for_inactivity_may_be_done_again_within_its_window(programme):
    client = programme
    invite = _invite(client)
    first = _join(client, invite["code"])
    headers = bearer(first["session_token"])
    client.post("/api/session/consent", headers=headers, json={})
    prompt = client.get("/api/session", headers=headers).json()["prompt"]
    client.post("/api/session/give", headers=headers,
                json={"iteration": prompt["iteration"], "object": right_object(_events(client, first["session_id"]),
                                                                                client.toml)})
    service = client.app.state.service
    assert service.abandon_idle(now=utcnow() + timedelta(hours=1)) == [first["session_id"]]
    again = _join(client, invite["code"])
    assert again["session_id"] != first["session_id"]
    assert again["programme"]["session"] == 1 and again["programme"]["status"] == "due"
    tried, retry = _robot(client, first["session_id"]), _robot(client, again["session_id"])
    assert retry["q"] == tried["q"] and any(v != 0 for values in tried["q"].values() for v in values)
