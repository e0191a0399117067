"""Shared fixtures and helpers of the server and store tests (imported by test_server_*/test_store_*).

Every test gets a fresh database: a SQLite file in tmp_path always, and a scratch
PostgreSQL database when BABBLELAB_TEST_POSTGRES_URL is set (scripts/ci-postgres.sh).
"""

from __future__ import annotations

import os
import secrets
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx
import psutil
import pytest
from sqlalchemy import MetaData, create_engine, func, select, text
from sqlalchemy.engine import make_url

from babblelab.store import open_store, repo
from babblelab.store.db import session_factory
from babblelab.study import parse_study

POSTGRES_URL = os.environ.get("BABBLELAB_TEST_POSTGRES_URL")
REPO_ROOT = Path(__file__).resolve().parents[1]
BABBLELAB = str(Path(sys.executable).with_name("babblelab"))  # the installed entry point

# Converges (MAR >= 0.9 after >= 5 trials) when every give is right; else stops at 8.
STUDY_TOML = """
slug = "{slug}"
title = "Server test study"
seed = 11

[end]
rule = "converged"
criterion = 0.9
window = 5
min_iterations = 5
max_iterations = 8
"""

BACKENDS = ["sqlite", pytest.param("postgres", marks=[
    pytest.mark.postgres,
    pytest.mark.skipif(not POSTGRES_URL, reason="BABBLELAB_TEST_POSTGRES_URL not set (see scripts/ci-postgres.sh)"),
])]


@pytest.fixture(params=BACKENDS)
def db_url(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[str]:
    """A URL of an empty database of the parametrised backend, dropped after the test."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'babblelab.sqlite'}"
        return
    yield from fresh_postgres()


def fresh_postgres() -> Iterator[str]:
    base = make_url(POSTGRES_URL)
    name = f"bl_test_{secrets.token_hex(6)}"
    admin = create_engine(base, isolation_level="AUTOCOMMIT")
    with admin.connect() as connection:
        connection.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield base.set(database=name).render_as_string(hide_password=False)
    finally:
        with admin.connect() as connection:
            connection.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


def study_toml(slug: str = "srv", **end: object) -> str:
    toml = STUDY_TOML.format(slug=slug)
    for key, value in end.items():  # override [end] keys, e.g. rule="max_iterations"
        rendered = f'"{value}"' if isinstance(value, str) else str(value)
        toml = "\n".join(line for line in toml.splitlines() if not line.startswith(f"{key} ="))
        toml = toml.replace("[end]", f"[end]\n{key} = {rendered}")
    return toml


@contextmanager
def app_client(db_url: str, audio_dir: Path, **app_options: object) -> Iterator[object]:
    """A TestClient on a fresh app over ``db_url`` (``client.db_url`` set); the engine is disposed after."""
    from fastapi.testclient import TestClient

    from babblelab.server.app import create_app

    app = create_app(db_url, audio_dir=audio_dir, **app_options)
    with TestClient(app) as test_client:
        test_client.db_url = db_url
        yield test_client
    app.state.engine.dispose()


@pytest.fixture
def admin_client(db_url: str, tmp_path: Path) -> Iterator[object]:
    """A TestClient on the default study ("srv") with one admin, alice (see create_admin)."""
    create_study(db_url)
    create_admin(db_url)
    with app_client(db_url, tmp_path / "audio") as test_client:
        yield test_client


def join(client, consent: bool = False) -> tuple[str, str]:
    """Join the default study: (session token, session id), consented when asked."""
    body = client.post("/api/studies/srv/join").json()
    if consent:
        client.post("/api/session/consent", headers=bearer(body["session_token"]), json={})
    return body["session_token"], body["session_id"]


def create_study(url: str, toml: str | None = None) -> str:
    toml = toml or study_toml()
    engine = open_store(url)
    try:
        with session_factory(engine)() as db, db.begin():
            return repo.create_study(db, parse_study(toml), toml)[0].slug
    finally:
        engine.dispose()


def create_admin(url: str, username: str = "alice", password: str = "correct horse battery") -> tuple[str, str]:
    engine = open_store(url)
    try:
        with session_factory(engine)() as db, db.begin():
            repo.create_admin(db, username, password)
    finally:
        engine.dispose()
    return username, password


def preview_token(url: str, slug: str = "srv") -> str:
    """A valid preview-link token for ``slug``, made as ``babblelab study preview`` makes it."""
    from babblelab.server.previews import make_preview

    engine = open_store(url)
    try:
        with session_factory(engine)() as db, db.begin():
            return make_preview(db, slug).token
    finally:
        engine.dispose()


def days_pass(url: str, participant: str, days: int) -> None:
    """Move the participant's sessions ``days`` into the past: a programme's schedule is computed from
    them and the clock, so the server sees those days as gone."""
    from datetime import timedelta

    from babblelab.store.models import SessionRow

    engine = open_store(url)
    try:
        with session_factory(engine)() as db, db.begin():
            for row in db.query(SessionRow).filter(SessionRow.participant_id == participant):
                row.created_at -= timedelta(days=days)
                if row.ended_at is not None:
                    row.ended_at -= timedelta(days=days)
    finally:
        engine.dispose()


def stored_events(url: str, session_id: str) -> list[tuple[int, str, dict]]:
    engine = open_store(url)
    try:
        with session_factory(engine)() as db, db.begin():
            return [(e.seq, e.type, e.data) for e in repo.events_of(db, session_id)]
    finally:
        engine.dispose()


def row_counts(url: str) -> dict[str, int]:
    """Rows per table, admin tokens left out (a login is not a change to the study)."""
    engine = open_store(url)
    try:
        metadata = MetaData()
        metadata.reflect(engine)
        with engine.connect() as connection:
            return {name: connection.scalar(select(func.count()).select_from(table))
                    for name, table in metadata.tables.items() if name not in ("admin_tokens", "alembic_version")}
    finally:
        engine.dispose()


def right_object(events: list[tuple[int, str, dict]], toml: str | None = None) -> str:
    """The object that satisfies the robot's pending need (the test peeks at the log)."""
    study = parse_study(toml or study_toml())
    need = [data for _, kind, data in events if kind == "need_expressed"][-1]["need"]
    return next(o.id for o in study.objects if o.satisfies == need)


def wrong_object(events: list[tuple[int, str, dict]], toml: str | None = None) -> str:
    study = parse_study(toml or study_toml())
    need = [data for _, kind, data in events if kind == "need_expressed"][-1]["need"]
    return next(o.id for o in study.objects if o.satisfies != need)


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


class CheckedThread(threading.Thread):
    """A thread whose failure fails the test: ``finish`` joins it and raises, in the test's own
    thread, what it raised (an exception left in a thread only becomes a warning)."""

    def __init__(self, target=None, args: tuple = (), name: str | None = None) -> None:
        super().__init__(target=target, args=args, name=name, daemon=True)
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            super().run()
        except BaseException as error:  # kept for finish()
            self.error = error

    def finish(self, timeout: float = 60.0) -> None:
        self.join(timeout)
        assert not self.is_alive(), f"{self.name} still runs after {timeout} s"
        if self.error is not None:
            raise AssertionError(f"{self.name} failed: {self.error!r}") from self.error


# A real server process ------------------------------------------------------------------------

def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def listens_on(process: subprocess.Popen, port: int) -> bool:
    """Whether ``process`` itself listens on ``port`` (not another process that took the port)."""
    try:
        sockets = psutil.Process(process.pid).net_connections("tcp")
    except psutil.NoSuchProcess:
        return False
    return any(s.status == psutil.CONN_LISTEN and s.laddr.port == port for s in sockets)


class ServerProcess:
    """``babblelab serve`` as a child process on a free loopback port."""

    QUIET = ("--no-access-log", "--log-level", "warning")
    BIND_ATTEMPTS = 3  # a port found free may be taken by another process before the server binds it

    def __init__(self, url: str, workdir: Path, port: int | None = None, options: tuple[str, ...] = QUIET):
        self.url = url
        self.options = options
        self.workdir = workdir
        self.port_was_chosen = port is not None
        self.process: subprocess.Popen[bytes] | None = None
        self._use_port(port or free_port())

    def _use_port(self, port: int) -> None:
        self.port = port
        self.base = f"http://127.0.0.1:{self.port}"
        self.log = self.workdir / f"serve-{self.port}.log"

    def start(self, timeout: float = 120.0) -> ServerProcess:  # a loaded CI machine may take a minute
        for _ in range(1 if self.port_was_chosen else self.BIND_ATTEMPTS):
            if self._launch(timeout):
                return self
            self._use_port(free_port())
        raise RuntimeError(f"every free port found was taken before the server bound it: {self.log.read_text()[-2000:]}")

    def _launch(self, timeout: float) -> bool:
        """Start the server and wait until it answers; False when another process took its port first."""
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        env.pop("BABBLELAB_DATABASE_URL", None)
        with self.log.open("ab") as log:
            self.process = subprocess.Popen(
                [BABBLELAB, "serve", "--db", self.url, "--port", str(self.port),
                 "--audio-dir", str(self.workdir / "audio"), *self.options],
                cwd=self.workdir, env=env, stdout=log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                printed = self.log.read_text()
                if "address already in use" in printed and not self.port_was_chosen:
                    return False
                raise RuntimeError(f"server exited: {printed[-2000:]}")
            if self._answers() and self._listens():  # ours, not another process on the same port
                return True
            time.sleep(0.1)
        self.kill()  # a server that never answered must not outlive the test
        raise RuntimeError(f"server did not start: {self.log.read_text()[-2000:]}")

    def _answers(self) -> bool:
        try:
            return httpx.get(f"{self.base}/healthz", timeout=1.0).status_code == 200
        except httpx.HTTPError:
            return False

    def _listens(self) -> bool:
        assert self.process is not None
        return listens_on(self.process, self.port)

    def kill(self) -> None:
        """SIGKILL: no shutdown handler runs, exactly like a crash."""
        if self.process and self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=10)

    def stop(self) -> None:
        if self.process and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=10)


def wait_for_page(url: str, process: subprocess.Popen, timeout: float = 150.0) -> httpx.Response:
    """The first answer from ``url``, failing early if the serving ``process`` exits."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise AssertionError(f"the server exited with {process.returncode}")
        try:
            return httpx.get(url, timeout=30)
        except httpx.HTTPError:
            time.sleep(0.2)
    raise AssertionError(f"{url} did not answer in {timeout} s")


def probed_programme_toml(slug: str = "prog", max_iterations: int = 5) -> str:
    """A two-session programme whose second session opens with two retention probes; no questionnaire."""
    return f"""
slug = "{slug}"
title = "Programme with retention probes"
seed = 3

[end]
rule = "max_iterations"
max_iterations = {max_iterations}
min_iterations = 1

[questionnaires]
sam = false
likert = false
comments = false

[programme]
sessions = 2
every_days = 2
window_days = 1
retention_trials = 2
"""
