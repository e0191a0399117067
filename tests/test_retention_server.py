"""Retention probes over the API, on SQLite and PostgreSQL: no feedback, recorded apart, resumed after a restart."""

from __future__ import annotations

import csv
import json

import psychds_rules
from babblelab.dataset import CODEBOOK, find_table
from babblelab.store import open_store, repo
from babblelab.store.db import session_factory
from babblelab.store.export import export_study
from babblelab.study import parse_study
from server_helpers import (  # noqa: F401  (db_url is a fixture)
    app_client,
    bearer,
    create_study,
    days_pass,
    db_url,
    probed_programme_toml,
    right_object,
    stored_events,
)

PROBED_TOML = probed_programme_toml()
STUDY = parse_study(PROBED_TOML)


def _invite(url: str) -> tuple[str, str]:
    engine = open_store(url)
    try:
        with session_factory(engine)() as db, db.begin():
            code, participant = repo.create_invite(db, repo.study_by_slug(db, "prog"))
            return code, participant.id
    finally:
        engine.dispose()


def _join(client, code: str) -> tuple[dict, dict]:
    joined = client.post("/api/studies/prog/join", json={"invite": code}).json()
    return joined, bearer(joined["session_token"])


def _events(client, session_id: str) -> list[tuple[int, str, dict]]:
    """The stored log, read through the app's own engine (cheaper than opening the store per give)."""
    with client.app.state.service.read() as db, db.begin():
        return [(e.seq, e.type, e.data) for e in repo.events_of(db, session_id)]


def _train(client, headers: dict, session_id: str) -> dict:
    state = client.get("/api/session", headers=headers).json()
    while state["phase"] == "trial":
        events = _events(client, session_id)
        reply = client.post("/api/session/give", headers=headers,
                            json={"iteration": state["prompt"]["iteration"], "object": right_object(events, PROBED_TOML)})
        assert reply.status_code == 200, reply.text
        state = client.get("/api/session", headers=headers).json()
    return state


def _probed_need(client, session_id: str) -> str:
    return [data for _, kind, data in _events(client, session_id) if kind == "probe_prompted"][-1]["need"]


def _object_for(need: str, right: bool) -> str:
    return next(o.id for o in STUDY.objects if (o.satisfies == need) == right)


def test_a_later_session_opens_with_probes_that_give_no_feedback_and_survive_a_restart(db_url, tmp_path, clear_of_midnight):
    create_study(db_url, PROBED_TOML)
    code, participant = _invite(db_url)
    with app_client(db_url, tmp_path / "audio") as client:
        first, headers = _join(client, code)
        client.post("/api/session/consent", headers=headers, json={})
        assert client.get("/api/session", headers=headers).json()["probe"] is None  # session 1 has none
        assert _train(client, headers, first["session_id"])["phase"] == "done"
        days_pass(db_url, participant, 2)

        second, headers = _join(client, code)
        state = client.get("/api/session", headers=headers).json()
        assert state["phase"] == "probe" and state["prompt"] is None
        assert {k: state["probe"][k] for k in ("probe", "of")} == {"probe": 1, "of": 2}
        refused = client.post("/api/session/probe", headers=headers, json={"probe": 1, "object": "cookie"})
        assert refused.status_code == 409 and "consent first" in refused.json()["detail"]
        client.post("/api/session/consent", headers=headers, json={})
        early = client.post("/api/session/give", headers=headers, json={"iteration": 1, "object": "cookie"})
        assert early.status_code == 409 and "retention probe 1 is waiting" in early.json()["detail"]

        wrong = _object_for(_probed_need(client, second["session_id"]), right=False)
        reply = client.post("/api/session/probe", headers=headers, json={"probe": 1, "object": wrong,
                                                                          "reaction_time_ms": 1500})
        assert reply.status_code == 200, reply.text
        assert set(reply.json()) == {"probe", "next_probe", "next"}  # no reward, no expression, no sound
        assert reply.json()["next_probe"]["probe"] == 2 and reply.json()["next"] is None
        logged = len(_events(client, second["session_id"]))
        assert client.post("/api/session/probe", headers=headers,
                           json={"probe": 1, "object": wrong}).json() == reply.json()  # a resend
        other = _object_for(_probed_need(client, second["session_id"]), right=True)
        conflict = client.post("/api/session/probe", headers=headers, json={"probe": 1, "object": other})
        assert conflict.status_code == 409 and len(_events(client, second["session_id"])) == logged

    with app_client(db_url, tmp_path / "audio") as client:  # a new server process: nothing cached
        state = client.get("/api/session", headers=headers).json()
        assert state["phase"] == "probe" and state["probe"]["probe"] == 2
        right = _object_for(_probed_need(client, second["session_id"]), right=True)
        with client.websocket_connect(f"/ws/session?token={second['session_token']}") as socket:  # as over HTTP
            socket.send_json({"type": "probe", "probe": 2, "object": right, "id": 7})
            last = socket.receive_json()
        assert last["type"] == "probe_answer" and last["id"] == 7, last
        assert last["next_probe"] is None and last["next"]["iteration"] == 1
        assert _train(client, headers, second["session_id"])["phase"] == "done"

    answered = [data for _, kind, data in stored_events(db_url, second["session_id"]) if kind == "probe_answered"]
    assert [(a["probe"], a["correct"]) for a in answered] == [(1, False), (2, True)]
    _check_the_export(db_url, tmp_path / "export")
    if db_url.startswith("sqlite"):  # the report reads the same tables from either store; once is enough (~15 s)
        _check_the_report(db_url, tmp_path / "report")


def _check_the_export(url: str, out) -> None:
    engine = open_store(url)
    try:
        export_study(engine, "prog", out)
    finally:
        engine.dispose()
    with find_table(out, "probes").open(newline="") as file:
        probes = list(csv.DictReader(file))
    assert [(p["programme_session"], p["probe"], p["correct"]) for p in probes] == [("2", "1", "false"),
                                                                                    ("2", "2", "true")]
    assert probes[0]["reaction_time_ms"] == "1500.0" and all(p["word"] and p["need"] for p in probes)
    with find_table(out, "sessions").open(newline="") as file:
        sessions = sorted(csv.DictReader(file), key=lambda r: r["programme_session"])
    assert [(s["retention_probes"], s["retention_accuracy"]) for s in sessions] == [("0", ""), ("2", "0.5")]
    with find_table(out, "trials").open(newline="") as file:
        assert len(list(csv.DictReader(file))) == 10  # the probes are not training trials
    codebook = (out / CODEBOOK).read_text(encoding="utf-8")
    assert "description-probes_data.csv,correct," in codebook
    described = {v["name"] for v in json.loads((out / "dataset_description.json").read_text())["variableMeasured"]}
    assert {"probe", "correct", "retention_accuracy"} <= described
    found = psychds_rules.validate(out)
    assert not found.errors, found.errors


def _check_the_report(url: str, out) -> None:
    """``analyze`` shows the programme: per session (the probes' accuracy beside the training's), figure, tables."""
    from babblelab.analysis.report import analyze

    result = analyze(url, out, study="prog", n_resamples=200)
    block = result["programme"]
    assert [(r["programme_session"], r["sessions"], r["retention_accuracy"], r["probed_sessions"])
            for r in block["by_session"]] == [(1, 1, None, 0), (2, 1, 0.5, 1)]
    assert list(block["curves"]) == [next(iter(block["curves"]))] and set(next(iter(block["curves"].values()))) == {"1", "2"}
    assert block["session_effect"]["human_accuracy"]["wald_p"] is None  # one participant: no model
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "Learning across the programme" in page and 'alt="Human accuracy and retention by programme session"' in page
    assert (out / "figures" / "programme_sessions.svg").stat().st_size > 1000
    with (out / "tables" / "programme_by_session.csv").open(newline="") as file:
        assert [row["retention_accuracy"] for row in csv.DictReader(file)] == ["", "0.5"]
