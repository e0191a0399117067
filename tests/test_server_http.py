"""The participant API over HTTP, in-process (real engine, real database, real app)."""

from __future__ import annotations

import base64
import csv
import struct
import threading
import zlib

import pytest
from fastapi.testclient import TestClient

from babblelab.dataset import find_table
from babblelab.server.app import create_app
from babblelab.session import Event, Session
from babblelab.store import open_store
from babblelab.store.export import export_study
from babblelab.study import parse_study
from server_helpers import (  # noqa: F401  (db_url is a fixture)
    CheckedThread,
    app_client,
    bearer,
    create_study,
    db_url,
    right_object,
    stored_events,
    study_toml,
    wrong_object,
)

QUESTIONNAIRE = {
    "sam": {"valence": 4, "arousal": 2, "dominance": 5},
    "likert": {"reaction_wanted": 5, "visual_wanted": 4, "audible_wanted": 3, "response_unwanted": 2, "appearance": 1},
    "comments": "The robot was cute.",
}


def png(width: int = 8, height: int = 8, shade: int = 120) -> bytes:
    """A real, minimal greyscale PNG."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    raw = b"".join(b"\x00" + bytes([shade]) * width for _ in range(height))
    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")


@pytest.fixture
def client(db_url, tmp_path):
    create_study(db_url)
    with app_client(db_url, tmp_path / "audio", max_image_bytes=64 * 1024) as test_client:
        yield test_client


def join(client, **params) -> tuple[str, str]:
    response = client.post("/api/studies/srv/join", params=params)
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["condition_hidden"] is True and "condition" not in body
    return body["session_token"], body["session_id"]


def consented(client) -> tuple[str, str, dict]:
    token, session_id = join(client)
    state = client.post("/api/session/consent", headers=bearer(token), json={}).json()
    assert state["consented"] is True
    return token, session_id, bearer(token)


def test_full_session_converges_by_the_end_rule_and_exports(client, tmp_path):
    token, session_id = join(client)
    headers = bearer(token)
    state = client.get("/api/session", headers=headers).json()
    assert state["phase"] == "trial" and state["consented"] is False and state["iteration"] == 1
    assert state["prompt"]["audio_url"] == f"/api/audio/word/{state['prompt']['word']}.wav"
    assert [o["id"] for o in state["study"]["objects"]] == ["cookie", "drink", "teddy"]
    assert len(state["study"]["likert_items"]) == 5
    client.post("/api/session/consent", headers=headers, json={})
    prompt, outcomes = state["prompt"], []
    while prompt is not None:  # an ideal caregiver: every give is right
        obj = right_object(stored_events(client.db_url, session_id))
        response = client.post("/api/session/give", headers=headers, json={"iteration": prompt["iteration"], "object": obj})
        assert response.status_code == 200, response.text
        outcome = response.json()
        outcomes.append(outcome)
        prompt = outcome["next"]
    assert [o["reward"] for o in outcomes] == [1] * 5  # converged: MAR = 1 >= 0.9 at n = m = 5
    assert outcomes[-1]["ended"] is True and all(not o["ended"] for o in outcomes[:-1])
    assert all(o["expression"] != "sad" and o["sound_url"].endswith(".wav") for o in outcomes)
    state = client.get("/api/session", headers=headers).json()
    assert state["phase"] == "questionnaire" and state["prompt"] is None and state["completion_code"] is None
    assert state["last_outcome"] == outcomes[-1]
    done = client.post("/api/session/questionnaire", headers=headers, json=QUESTIONNAIRE).json()
    assert done["phase"] == "done" and len(done["completion_code"]) >= 6

    out = tmp_path / "export"
    engine = open_store(client.db_url)
    export_study(engine, "srv", out)
    from babblelab.store import repo
    from babblelab.store.db import session_factory

    with session_factory(engine)() as db:
        counts = repo.session_counts(db, repo.study_by_slug(db, "srv").id)
    assert counts == {"sessions": 1, "ended": 1, "pilot": 0}
    engine.dispose()
    trials = list(csv.DictReader(find_table(out, "trials").open()))
    assert [(t["session"], t["iteration"], t["reward"], t["expression"]) for t in trials] == [
        (session_id, str(i + 1), "1", o["expression"]) for i, o in enumerate(outcomes)]
    sessions = list(csv.DictReader(find_table(out, "sessions").open()))
    assert len(sessions) == 1 and sessions[0]["end_reason"] == "converged"
    assert sessions[0]["converged"] == "true" and sessions[0]["convergence_time"] == "5"
    answers = list(csv.DictReader(find_table(out, "questionnaires").open()))
    assert answers[0]["sam_valence"] == "4" and answers[0]["likert_appearance"] == "1"
    assert answers[0]["comments"] == "The robot was cute."
    everything = "".join(p.read_text() for p in out.rglob("*") if p.is_file())
    assert token not in everything


def test_a_resent_give_returns_the_stored_outcome_and_changes_nothing(client):
    _token, session_id, headers = consented(client)
    first = client.post("/api/session/give", headers=headers, json={"iteration": 1, "object": "cookie"})
    events = stored_events(client.db_url, session_id)
    again = client.post("/api/session/give", headers=headers, json={"iteration": 1, "object": "cookie"})
    assert again.status_code == 200 and again.json() == first.json()
    # another object for an answered iteration is not a resend but a conflict
    other = client.post("/api/session/give", headers=headers, json={"iteration": 1, "object": "drink"})
    assert other.status_code == 409
    client.app.state.service.cache.clear()  # and after a restart, from the log
    again = client.post("/api/session/give", headers=headers, json={"iteration": 1, "object": "cookie"})
    assert again.json() == first.json()
    other = client.post("/api/session/give", headers=headers, json={"iteration": 1, "object": "teddy"})
    assert other.status_code == 409
    assert stored_events(client.db_url, session_id) == events


def test_concurrent_duplicate_gives_are_applied_once(client, tmp_path):
    """Duplicates race inside one server (queued per session) and across two (the log decides)."""
    _token, session_id, headers = consented(client)
    other = create_app(client.db_url, audio_dir=tmp_path / "audio")
    replies, barrier = [], threading.Barrier(8, timeout=60)
    with TestClient(other) as second:
        second.get("/api/session", headers=headers)  # both servers hold the session in their cache

        def send(server) -> None:
            barrier.wait()
            replies.append(server.post("/api/session/give", headers=headers, json={"iteration": 1, "object": "drink"}))

        threads = [CheckedThread(target=send, args=(client if i % 2 else second,)) for i in range(8)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.finish()
    other.state.engine.dispose()
    assert {r.status_code for r in replies} == {200}
    assert len({r.text for r in replies}) == 1
    kinds = [kind for _, kind, _ in stored_events(client.db_url, session_id)]
    assert kinds.count("object_given") == 1 and kinds.count("outcome") == 1


def test_two_processes_sharing_the_database_never_serve_a_stale_session(client, tmp_path):
    _token, session_id, headers = consented(client)
    other = create_app(client.db_url, audio_dir=tmp_path / "audio")  # a second server on the same DB
    with TestClient(other) as second:
        one = client.post("/api/session/give", headers=headers, json={"iteration": 1, "object": "cookie"}).json()
        two = second.post("/api/session/give", headers=headers, json={"iteration": 2, "object": "cookie"}).json()
        three = client.post("/api/session/give", headers=headers, json={"iteration": 3, "object": "cookie"})
        assert three.status_code == 200, three.text  # the first server reloaded the log: it saw iteration 2
        assert second.get("/api/session", headers=headers).json()["iteration"] == 4
        assert one["next"]["iteration"] == 2 and two["next"]["iteration"] == 3
    other.state.engine.dispose()
    stored = stored_events(client.db_url, session_id)
    assert [seq for seq, _, _ in stored] == list(range(len(stored)))
    # The first server caught its cached robot up with the other's events instead of replaying:
    # it holds exactly the robot a replay of the whole log builds.
    caught_up = client.app.state.service.cache.take(session_id)
    replayed = Session.replay(parse_study(study_toml()), [Event(seq, kind, data) for seq, kind, data in stored])
    assert caught_up is not None and caught_up.events == replayed.events
    assert caught_up.robot_digest() == replayed.robot_digest()


def test_a_reload_gets_the_same_prompt_with_the_same_robot(client):
    _token, _session_id, headers = consented(client)
    client.post("/api/session/give", headers=headers, json={"iteration": 1, "object": "teddy"})
    before = client.get("/api/session", headers=headers).json()
    client.app.state.service.cache.clear()
    after = client.get("/api/session", headers=headers).json()
    assert after == before and after["prompt"]["iteration"] == 2


def _unchanged(client, session_id, send, status, fragment):
    """``send()`` answers ``status`` with ``fragment`` in its detail, and the session's log is as it was before."""
    before = stored_events(client.db_url, session_id)
    response = send()
    assert response.status_code == status, response.text
    detail = response.json()["detail"]
    assert isinstance(detail, str) and fragment in detail
    assert stored_events(client.db_url, session_id) == before


@pytest.mark.parametrize("body, status, fragment", [
    ({"iteration": 2, "object": "cookie"}, 409, "not the pending one"),
    ({"iteration": 0, "object": "cookie"}, 409, "not the pending one"),
    ({"iteration": 1, "object": "banana"}, 422, "unknown object 'banana'"),
    ({"iteration": 1}, 422, "object: Field required"),
    ({"iteration": "one", "object": "cookie"}, 422, "iteration"),
    ({"iteration": 1, "object": "cookie", "extra": 1}, 422, "extra"),
    ({"iteration": 1, "object": "cookie", "image": "%%%not base64%%%"}, 422, "not valid base64"),
    ({"iteration": 1, "object": "cookie", "image": base64.b64encode(b"GIF89a....").decode()}, 422, "not a PNG"),
    ({"iteration": 1, "object": "cookie", "image": "A" * 100_000}, 413, "larger than"),
    ({"iteration": 1, "object": "cookie", "reaction_time_ms": -5}, 422, "reaction_time_ms"),
])
def test_bad_gives_are_clear_4xx_and_change_nothing(client, body, status, fragment):
    _token, session_id, headers = consented(client)
    _unchanged(client, session_id, lambda: client.post("/api/session/give", headers=headers, json=body), status, fragment)


def test_non_json_and_huge_bodies_are_refused(client):
    _token, session_id, headers = consented(client)
    _unchanged(client, session_id, lambda: client.post(
        "/api/session/give", headers={**headers, "Content-Type": "application/json"}, content=b"{nope"), 422, "JSON")
    _unchanged(client, session_id, lambda: client.post("/api/session/give", headers=headers, content=b"x" * 200_000),
               413, "larger than")


def test_give_before_consent_and_questionnaire_before_the_end_are_409(client):
    token, session_id = join(client)
    headers = bearer(token)
    _unchanged(client, session_id, lambda: client.post(
        "/api/session/give", headers=headers, json={"iteration": 1, "object": "cookie"}), 409, "consent first")
    client.post("/api/session/consent", headers=headers, json={})
    _unchanged(client, session_id, lambda: client.post("/api/session/questionnaire", headers=headers, json=QUESTIONNAIRE),
               409, "after the last trial")


def _finish(client, session_id, headers) -> None:
    prompt = client.get("/api/session", headers=headers).json()["prompt"]
    while prompt is not None:
        obj = wrong_object(stored_events(client.db_url, session_id))
        prompt = client.post("/api/session/give", headers=headers, json={"iteration": prompt["iteration"], "object": obj}).json()["next"]


def test_questionnaire_is_validated_and_answered_once(client):
    _token, session_id, headers = consented(client)
    _finish(client, session_id, headers)
    _unchanged(client, session_id, lambda: client.post(
        "/api/session/give", headers=headers, json={"iteration": 9, "object": "cookie"}), 409, "ended")

    def answer(body):
        return lambda: client.post("/api/session/questionnaire", headers=headers, json=body)

    _unchanged(client, session_id, answer({**QUESTIONNAIRE, "sam": {"valence": 6, "arousal": 2, "dominance": 5}}),
               422, "sam.valence")
    _unchanged(client, session_id, answer({"comments": "no scales"}), 422, "sam")
    _unchanged(client, session_id, answer({**QUESTIONNAIRE, "comments": "x" * 5001}), 422, "comments")
    first = client.post("/api/session/questionnaire", headers=headers, json=QUESTIONNAIRE).json()
    again = client.post("/api/session/questionnaire", headers=headers, json={**QUESTIONNAIRE, "comments": "changed"})
    assert again.status_code == 200 and again.json() == first
    answered = [d for _, kind, d in stored_events(client.db_url, session_id) if kind == "questionnaire_answered"]
    assert len(answered) == 1 and answered[0]["comments"] == "The robot was cute."


def test_an_image_is_stored_by_hash_and_replays(client):
    _token, session_id, headers = consented(client)
    picture = png()
    response = client.post("/api/session/give", headers=headers,
                           json={"iteration": 1, "object": "cookie", "image": "data:image/png;base64," + base64.b64encode(picture).decode()})
    assert response.status_code == 200, response.text
    given = next(d for _, kind, d in stored_events(client.db_url, session_id) if kind == "object_given")
    import hashlib
    assert given["view"] == {"kind": "image", "sha256": hashlib.sha256(picture).hexdigest()}
    client.app.state.service.cache.clear()  # the replay needs the stored image
    assert client.get("/api/session", headers=headers).json()["iteration"] == 2


def test_pilot_and_invite_joins(client, tmp_path):
    from server_helpers import create_admin

    username, password = create_admin(client.db_url)
    admin = bearer(client.post("/api/admin/login", json={"username": username, "password": password}).json()["token"])
    preview = client.post("/api/admin/studies/srv/preview", headers=admin, json={}).json()["token"]
    pilot_reply = client.post("/api/studies/srv/join", json={"preview": preview})
    assert pilot_reply.status_code == 200, pilot_reply.text
    pilot_id = pilot_reply.json()["session_id"]
    _real_token, real_id = join(client)
    rows = {s["session_id"]: s for s in client.get("/api/admin/studies/srv/sessions", headers=admin).json()}
    assert rows[pilot_id]["pilot"] is True and rows[real_id]["pilot"] is False
    invite = client.post("/api/admin/studies/srv/invites", headers=admin, json={"count": 1}).json()["invites"][0]
    first = client.post("/api/studies/srv/join", json={"invite": invite["code"]}).json()
    reopened = client.post("/api/studies/srv/join", json={"invite": invite["code"]}).json()
    assert reopened["session_id"] == first["session_id"]  # an unfinished session resumes…
    assert client.get("/api/session", headers=bearer(first["session_token"])).status_code == 401  # …with a new token
    assert client.get("/api/session", headers=bearer(reopened["session_token"])).status_code == 200
    detail = client.get(f"/api/admin/sessions/{first['session_id']}", headers=admin).json()
    assert detail["participant"] == invite["participant"]
    assert client.post("/api/studies/srv/join", json={"invite": "guess"}).status_code == 404
    assert client.post("/api/studies/nope/join").status_code == 404

    out = tmp_path / "export"
    engine = open_store(client.db_url)
    export_study(engine, "srv", out, include_pilot=True)
    engine.dispose()
    real = {r["session"] for r in csv.DictReader(find_table(out, "sessions").open())}
    pilot = list(csv.DictReader(find_table(out / "data" / "pilot", "sessions").open()))
    assert pilot_id not in real and real_id in real
    assert [(r["session"], r["pilot"]) for r in pilot] == [(pilot_id, "true")]


def test_static_app_is_served_or_a_placeholder_says_how_to_build_it(db_url, tmp_path):
    built = tmp_path / "built"
    built.mkdir()
    (built / "index.html").write_text("<!doctype html><title>app</title><p>the participant app</p>")
    for static_dir, expected in ((tmp_path / "absent", "web app not built; run make run"), (built, "the participant app")):
        app = create_app(db_url, audio_dir=tmp_path / "audio", static_dir=static_dir)
        with TestClient(app) as test_client:
            page = test_client.get("/app/")
            assert page.status_code == 200 and expected in page.text
            assert test_client.get("/", follow_redirects=False).headers["location"] == "/app/"
        app.state.engine.dispose()


def test_feedback_audio(client):
    sound = client.get("/api/audio/feedback/head_nod.wav")
    assert sound.status_code == 200 and sound.headers["content-type"] == "audio/wav" and sound.content[:4] == b"RIFF"
    assert client.get("/api/audio/feedback/nope.wav").status_code == 404


def test_word_audio_is_spoken_and_cached(client, tmp_path):
    word = client.get("/api/audio/word/nana.wav")
    assert word.status_code == 200 and word.content[:4] == b"RIFF" and len(word.content) > 2000
    assert (tmp_path / "audio" / "words" / "nana.wav").read_bytes() == word.content
    assert client.get("/api/audio/word/NaNa.wav").status_code == 404
    # only babbles (or a stored study's fixed words) are spoken: the cache cannot be filled at will
    refused = client.get("/api/audio/word/hello.wav")
    assert refused.status_code == 404 and "not a word this robot can babble" in refused.json()["detail"]
    assert not (tmp_path / "audio" / "words" / "hello.wav").exists()


def test_a_session_row_without_events_starts_lazily_like_a_fresh_robot(client):
    """A crash between the join's two transactions leaves a row with no events: it must start cleanly."""
    from babblelab.store import repo
    from babblelab.store.db import session_factory

    engine = open_store(client.db_url)
    with session_factory(engine)() as db, db.begin():
        study_row = repo.study_by_slug(db, "srv")
        participant = repo.new_participant(db, study_row, pilot=False)
        new = repo.open_session(db, study_row, parse_study(study_toml()), participant)
        condition, seed, index = new.row.condition, new.row.seed, new.row.session_index
    engine.dispose()
    state = client.get("/api/session", headers=bearer(new.token)).json()
    reference = Session.start(parse_study(study_toml()), condition=condition, seed=seed, session_index=index)
    assert state["prompt"]["word"] == reference.prompt.word
    assert stored_events(client.db_url, new.row.id) == [(e.seq, e.type, e.data) for e in reference.events]


def test_sift_perception_with_camera_images_replays_identically(db_url, tmp_path):
    import io

    from PIL import Image

    from babblelab.images.render import rendered_view

    toml = study_toml().replace('seed = 11', 'seed = 11\n[perception]\nkind = "sift"')
    create_study(db_url, toml)
    app = create_app(db_url, audio_dir=tmp_path / "audio")
    with TestClient(app) as test_client:
        body = test_client.post("/api/studies/srv/join").json()
        headers = bearer(body["session_token"])
        test_client.post("/api/session/consent", headers=headers, json={})
        replies = []
        for iteration, obj in ((1, "cookie"), (2, "teddy")):
            buffer = io.BytesIO()
            Image.fromarray(rendered_view(obj, iteration)).resize((256, 256)).save(buffer, format="PNG")
            response = test_client.post("/api/session/give", headers=headers, json={
                "iteration": iteration, "object": obj, "image": base64.b64encode(buffer.getvalue()).decode()})
            assert response.status_code == 200, response.text
            replies.append(response.json())
        before = test_client.get("/api/session", headers=headers).json()
        app.state.service.cache.clear()  # replay from the log, with the stored pictures
        assert test_client.get("/api/session", headers=headers).json() == before
        started = next(d for _, kind, d in stored_events(db_url, body["session_id"]) if kind == "session_started")
        assert started["perception"] == "sift"
    app.state.engine.dispose()



COMMON_TOML = study_toml("common") + """
[feedback]
common = "antenna_wag"

[[conditions]]
name = "control"
feedback = "common"
"""


def test_a_common_outcome_study_shows_its_one_expression_for_every_success(db_url, tmp_path):
    create_study(db_url, COMMON_TOML)
    with app_client(db_url, tmp_path / "audio") as client:
        joined = client.post("/api/studies/common/join").json()
        headers = bearer(joined["session_token"])
        client.post("/api/session/consent", headers=headers, json={})
        prompt, shown = client.get("/api/session", headers=headers).json()["prompt"], []
        while prompt is not None:
            obj = right_object(stored_events(db_url, joined["session_id"]), COMMON_TOML)
            reply = client.post("/api/session/give", headers=headers, json={"iteration": prompt["iteration"], "object": obj})
            assert reply.status_code == 200, reply.text
            shown.append(reply.json()["expression"])
            prompt = reply.json()["next"]
        needs = {data["need"] for _, kind, data in stored_events(db_url, joined["session_id"]) if kind == "need_expressed"}
    assert len(shown) >= 5 and set(shown) == {"antenna_wag"}
    started = next(data for _, kind, data in stored_events(db_url, joined["session_id"]) if kind == "session_started")
    assert started["feedback"] == "common" and len(needs) >= 2
