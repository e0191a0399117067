"""Smaller robustness defects: strict scores, a health check that checks, 413 for chunked bodies,
exports from read-only storage."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import tempfile
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url

from server_helpers import (  # noqa: F401 (db_url and admin_client are fixtures)
    BABBLELAB,
    POSTGRES_URL,
    ServerProcess,
    admin_client,
    app_client,
    bearer,
    create_study,
    db_url,
    join,
    stored_events,
    wrong_object,
)

SAM = {"valence": 3, "arousal": 3, "dominance": 3}
LIKERT = {"reaction_wanted": 3, "visual_wanted": 3, "audible_wanted": 3, "response_unwanted": 3, "appearance": 3}


def ended_session(client) -> tuple[str, dict]:
    token, session_id = join(client, consent=True)
    headers = bearer(token)
    prompt = client.get("/api/session", headers=headers).json()["prompt"]
    while prompt is not None:
        obj = wrong_object(stored_events(client.db_url, session_id))
        prompt = client.post("/api/session/give", headers=headers,
                             json={"iteration": prompt["iteration"], "object": obj}).json()["next"]
    return session_id, headers


def test_questionnaire_scores_must_be_json_integers(admin_client) -> None:
    session_id, headers = ended_session(admin_client)
    token = headers["Authorization"].removeprefix("Bearer ")
    before = stored_events(admin_client.db_url, session_id)
    for score, body in ((value, body) for value in (True, "5", 2.0, 3.5, None)
                        for body in ({"sam": {**SAM, "valence": value}, "likert": LIKERT},
                                     {"sam": SAM, "likert": {**LIKERT, "appearance": value}})):
        response = admin_client.post("/api/session/questionnaire", headers=headers, json=body)
        assert response.status_code == 422, (score, response.text)
        with admin_client.websocket_connect(f"/ws/session?token={token}") as ws:
            ws.send_json({"type": "questionnaire", **body})
            reply = ws.receive_json()
            assert reply["type"] == "error" and reply["status"] == 422, reply
    assert stored_events(admin_client.db_url, session_id) == before
    ok = admin_client.post("/api/session/questionnaire", headers=headers, json={"sam": SAM, "likert": LIKERT})
    assert ok.status_code == 200  # the integers themselves are fine


# /healthz ----------------------------------------------------------------------------------------

def test_healthz_answers_503_when_the_sqlite_file_is_gone(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'health.sqlite'}"
    with app_client(url, tmp_path / "audio") as client:
        assert client.get("/healthz").status_code == 200
        (tmp_path / "health.sqlite").rename(tmp_path / "moved.sqlite")
        gone = client.get("/healthz")
        assert gone.status_code == 503 and gone.json()["database"] == "unreachable"
        assert "moved" not in gone.text and "health.sqlite" not in gone.text  # no internals shown
        (tmp_path / "moved.sqlite").rename(tmp_path / "health.sqlite")
        assert client.get("/healthz").status_code == 200


@pytest.mark.postgres
@pytest.mark.skipif(not POSTGRES_URL, reason="BABBLELAB_TEST_POSTGRES_URL not set (see scripts/ci-postgres.sh)")
def test_healthz_answers_503_when_postgres_is_unreachable(tmp_path: Path) -> None:
    from server_helpers import fresh_postgres

    scratch = fresh_postgres()
    url = next(scratch)
    try:
        with app_client(url, tmp_path / "audio") as client:
            assert client.get("/healthz").status_code == 200
            admin = create_engine(make_url(POSTGRES_URL), isolation_level="AUTOCOMMIT")
            with admin.connect() as connection:  # the server's connections die, new ones are refused
                connection.execute(text(f'DROP DATABASE "{make_url(url).database}" WITH (FORCE)'))
            admin.dispose()
            assert client.get("/healthz").status_code == 503
    finally:
        scratch.close()


# Chunked bodies ------------------------------------------------------------------------------------

def test_an_oversize_chunked_body_is_413_on_a_real_server(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'chunked.sqlite'}"
    create_study(url)
    server = ServerProcess(url, tmp_path).start()
    try:
        token = httpx.post(f"{server.base}/api/studies/srv/join", timeout=30).json()["session_token"]
        headers = {**bearer(token), "Content-Type": "application/json"}

        def chunks(total: int) -> Iterator[bytes]:
            for _ in range(total // 65536):
                yield b" " * 65536

        big = httpx.post(f"{server.base}/api/session/give", headers=headers, content=chunks(4 * 1024 * 1024),
                         timeout=30)
        assert big.status_code == 413 and "larger than" in big.json()["detail"]
        small = httpx.post(f"{server.base}/api/session/consent", headers=headers, content=iter([b"{", b"}"]),
                           timeout=30)
        assert small.status_code == 200, small.text  # a small chunked body still reaches the app
        assert httpx.get(f"{server.base}/healthz", timeout=30).json()["status"] == "ok"
    finally:
        server.stop()


# Exports from read-only storage ---------------------------------------------------------------------

def _as_reader_without_write_access() -> list[str]:
    """Root ignores file modes: run the export as nobody, for whom the folder is read-only."""
    return ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"] if os.geteuid() == 0 else []


def test_export_reads_a_database_on_read_only_storage(tmp_path: Path) -> None:
    source = tmp_path / "live.sqlite"
    create_study(f"sqlite:///{source}")
    with app_client(f"sqlite:///{source}", tmp_path / "audio") as client:
        ended_session(client)
        join(client)  # and one still running
    # The server is done: its last connection checkpointed the WAL into the file.
    root = Path(tempfile.mkdtemp(prefix="babblelab-ro-"))
    try:
        root.chmod(0o755)
        store, out = root / "store", root / "out"
        store.mkdir()
        out.mkdir()
        out.chmod(0o777)
        shutil.copy(source, store / "study.sqlite")
        expected = subprocess.run([BABBLELAB, "export", "srv", "--db", f"sqlite:///{source}", "--out", str(root / "w")],
                                  capture_output=True, text=True, timeout=120)
        assert expected.returncode == 0, expected.stderr
        (store / "study.sqlite").chmod(stat.S_IRUSR | stat.S_IRGRP | stat.S_IROTH)
        store.chmod(0o555)
        listed_before = sorted(p.name for p in store.iterdir())
        result = subprocess.run([*_as_reader_without_write_access(), BABBLELAB, "export", "srv",
                                 "--db", f"sqlite:///{store / 'study.sqlite'}", "--out", str(out / "e")],
                                capture_output=True, text=True, timeout=120)
        assert result.returncode == 0, result.stderr
        assert sorted(p.name for p in store.iterdir()) == listed_before  # no -wal, no -shm, nothing written
        for name in (*(f"data/study-srv_description-{kind}_data.csv" for kind in ("trials", "sessions", "questionnaires")),
                     "data/events.jsonl"):
            assert (out / "e" / name).read_bytes() == (root / "w" / name).read_bytes(), name
        assert len((out / "e" / "data" / "study-srv_description-sessions_data.csv").read_text().splitlines()) == 3
    finally:
        if (root / "store").exists():
            (root / "store").chmod(0o755)
        shutil.rmtree(root, ignore_errors=True)


def test_export_refuses_a_read_only_database_of_an_older_schema(tmp_path: Path) -> None:
    import sqlite3

    database = tmp_path / "old.sqlite"
    create_study(f"sqlite:///{database}")
    with sqlite3.connect(database) as connection:
        connection.execute("UPDATE alembic_version SET version_num = '0000'")
    result = subprocess.run([BABBLELAB, "export", "srv", "--db", f"sqlite:///{database}", "--out", str(tmp_path / "e")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "schema is at revision 0000" in result.stderr
    assert "Traceback" not in result.stderr
