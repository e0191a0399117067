"""No credential in any log line: a real server's full log (access and debug) is searched for them."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import httpx
import pytest
from websockets.sync.client import connect

from babblelab.server import redact
from server_helpers import ServerProcess, bearer, create_admin, create_study, study_toml

PASSWORD = "correct horse battery"
# A panel's participant id resumes that person's session: as secret as a token.
PANEL_STUDY = study_toml("panel") + """
[recruitment]
provider = "generic"
id_param = "panel_pid"
"""


# The sync client: an event loop left running by another test (Playwright's) cannot break it.
def _websocket_round(base: str, token: str) -> None:
    with connect(f"{base.replace('http', 'ws')}/ws/session?token={token}", open_timeout=10) as ws:
        ws.send(json.dumps({"type": "state"}))
        ws.recv(timeout=10)


def _refused_websocket(base: str, token: str) -> None:
    with connect(f"{base.replace('http', 'ws')}/ws/session?token={token}", open_timeout=10) as ws:
        ws.recv(timeout=10)  # the error reply, then the server closes


def test_a_real_servers_log_carries_no_credential(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'logs.sqlite'}"
    create_study(url)
    create_study(url, PANEL_STUDY)
    create_admin(url)
    server = ServerProcess(url, tmp_path, options=("--log-level", "debug")).start()
    secrets_seen: list[str] = [PASSWORD]
    try:
        base = server.base
        login = httpx.post(f"{base}/api/admin/login", json={"username": "alice", "password": PASSWORD}, timeout=30)
        admin_token = login.json()["token"]
        secrets_seen.append(admin_token)
        httpx.post(f"{base}/api/admin/login", json={"username": "alice", "password": "wrong-Pa55word"}, timeout=30)
        secrets_seen.append("wrong-Pa55word")
        invite = httpx.post(f"{base}/api/admin/studies/srv/invites", headers=bearer(admin_token),
                            json={"count": 1}, timeout=30).json()["invites"][0]
        secrets_seen.append(invite["code"])
        assert httpx.get(invite["join_url"], timeout=30).status_code == 200  # the personal link a participant opens
        joined = httpx.post(f"{base}/api/studies/srv/join", json={"invite": invite["code"]}, timeout=30).json()
        token = joined["session_token"]
        secrets_seen.append(token)
        _websocket_round(base, token)
        _refused_websocket(base, "n0t-a-Real-s3ssion-token")
        secrets_seen.append("n0t-a-Real-s3ssion-token")
        httpx.get(f"{base}/api/session?token={token}", timeout=30)
        httpx.get(f"{base}/app/?study=srv&preview=pr3view-S1gned-t0ken", timeout=30)
        secrets_seen.append("pr3view-S1gned-t0ken")
        # panel_pid is the study's own id_param
        httpx.get(f"{base}/app/?study=panel&panel_pid=Pan3l-Part1cipant&SESSION_ID=x", timeout=30)
        httpx.get(f"{base}/app/?study=srv&PROLIFIC_PID=5f0c0ffee0ddba11", timeout=30)
        secrets_seen += ["Pan3l-Part1cipant", "5f0c0ffee0ddba11"]
        httpx.get(f"{base}/api/admin/studies", cookies={"babblelab_admin": admin_token}, timeout=30)
        httpx.get(f"{base}/api/admin/studies?admin_token={admin_token}", timeout=30)
    finally:
        server.stop()
    log = server.log.read_text()
    assert "/ws/session?token=REDACTED" in log  # the handshake lines are there, cleaned
    assert "invite=REDACTED" in log and "preview=REDACTED" in log
    assert "panel_pid=REDACTED" in log and "PROLIFIC_PID=REDACTED" in log
    leaked = [secret for secret in secrets_seen if secret in log]
    assert not leaked, f"credentials in the log: {leaked}"


@pytest.mark.parametrize("line, secret", [
    ("GET /ws/session?token=abc_DEF-123 HTTP/1.1", "abc_DEF-123"),
    ("GET /app/?study=s&invite=Inv1te-c0de&lang=sv", "Inv1te-c0de"),
    ("GET /app/?study=s&preview=eyJhbGciOi.eyJzdCI6.s1gn", "eyJhbGciOi.eyJzdCI6.s1gn"),
    ("next=%2Fapp%2F%3Fstudy%3Ds%26invite%3DEncoded123%26x%3D1", "Encoded123"),
    ('body {"username": "alice", "password": "hunter2 \\" with quote"}', "hunter2"),
    ("{'session_token': 'py-repr-T0ken'}", "py-repr-T0ken"),
    ("Authorization: Bearer adm1n.T0ken", "adm1n.T0ken"),
    ("Cookie: babblelab_admin=C00kie-value; other=1", "C00kie-value"),
    ("GET /app/?study=s&PROLIFIC_PID=5f3aP1d HTTP/1.1", "5f3aP1d"),
    ("GET /app/?study=s&id=S0na-id HTTP/1.1", "S0na-id"),
])
def test_redact_removes_every_kind_of_credential(line: str, secret: str) -> None:
    cleaned = redact.redact(line)
    assert secret not in cleaned and "REDACTED" in cleaned


def test_ordinary_text_is_left_alone() -> None:
    line = '127.0.0.1:5000 - "GET /app/?study=srv&lang=sv HTTP/1.1" 200 (the word nana, iteration=3)'
    assert redact.redact(line) == line


def test_every_logger_redacts_even_one_made_later(caplog: pytest.LogCaptureFixture) -> None:
    redact.install()
    caplog.set_level(logging.INFO)
    fresh = logging.getLogger("babblelab.tests.a_logger_nobody_configured")
    fresh.info("opened %s", "/ws/session?token=Fr3sh-secret")
    fresh.info("%s=%s", "invite", "Spl1t-secret")  # the name in the message, the value in the args
    try:
        raise ValueError("bad link /app/?invite=Tr4ceback-secret")
    except ValueError:
        fresh.exception("failed")
    access = logging.getLogger("uvicorn.access")
    access.info('%s - "%s %s HTTP/%s" %d', "127.0.0.1:1", "GET", "/app/?invite=Acc3ss-secret&x=1", "1.1", 200)
    text = "\n".join(caplog.handler.format(r) for r in caplog.records)
    for secret in ("Fr3sh-secret", "Spl1t-secret", "Tr4ceback-secret", "Acc3ss-secret"):
        assert secret not in text
    assert caplog.records[-1].args[2] == "/app/?invite=REDACTED&x=1"  # uvicorn's formatter unpacks args
