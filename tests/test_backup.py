"""Backups of a running server, and restoring them (real server process, real SQLite and PostgreSQL).

The promise checked: every give the server acknowledged before `babblelab backup` began is
in the restored database, and every restored session replays to the robot the live log
had at the same point.
"""

from __future__ import annotations

import json
import subprocess
import threading
import time
from datetime import UTC
from pathlib import Path

import httpx
import pytest

from babblelab.session import Event, Session
from babblelab.store import open_store, repo
from babblelab.store.db import session_factory
from babblelab.study import parse_study
from server_helpers import (  # noqa: F401  (db_url is a fixture)
    BABBLELAB,
    POSTGRES_URL,
    ServerProcess,
    bearer,
    create_study,
    db_url,
    fresh_postgres,
    study_toml,
)

# Long enough that the sessions are still running when the backup starts, however fast the machine.
TOML = study_toml(rule="max_iterations", max_iterations=5000)
OBJECTS = ("cookie", "drink", "teddy")
PARTICIPANTS = 3


class Giver(threading.Thread):
    """A participant giving as fast as the server answers, until told to stop or the session ends."""

    def __init__(self, base: str, number: int):
        super().__init__(daemon=True)
        self.base, self.number = base, number
        self.stop = threading.Event()
        self.acked: list[float] = []  # monotonic time each give was acknowledged
        self.session_id = ""
        self.refused = ""  # a give the server refused, or what broke this thread (the test fails on it)
        self.finished = False  # the session reached its last trial: a fast participant may, whatever the others do

    def run(self) -> None:
        try:
            self._give_until_stopped()
        except Exception as error:  # reported to the test's own thread, which fails on it
            self.refused = f"{type(error).__name__}: {error}"

    def _give_until_stopped(self) -> None:
        joined = httpx.post(f"{self.base}/api/studies/srv/join", timeout=10).json()
        self.session_id = joined["session_id"]
        with httpx.Client(base_url=self.base, headers=bearer(joined["session_token"]), timeout=10) as client:
            client.post("/api/session/consent", json={})
            iteration = client.get("/api/session").json()["iteration"]
            while not self.stop.is_set():
                obj = OBJECTS[(self.number + iteration) % 3]
                response = client.post("/api/session/give", json={"iteration": iteration, "object": obj})
                if response.status_code != 200:
                    self.refused = response.text
                    return
                self.acked.append(time.monotonic())
                if response.json()["next"] is None:
                    self.finished = True
                    return
                iteration += 1

    def done(self) -> bool:
        return self.finished or bool(self.refused)


def wait_until(condition, what: str, timeout: float = 90.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def cli(*arguments: str) -> dict:
    done = subprocess.run([BABBLELAB, *arguments], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def sessions_and_events(url: str) -> dict[str, list]:
    engine = open_store(url)
    try:
        with session_factory(engine)() as db, db.begin():
            study_row = repo.study_by_slug(db, "srv")
            return {row.id: [Event(e.seq, e.type, e.data) for e in repo.events_of(db, row.id)]
                    for row in repo.sessions_of_study(db, study_row.id)}
    finally:
        engine.dispose()


def empty_database(kind: str, tmp_path: Path):
    if kind == "sqlite":
        yield f"sqlite:///{tmp_path / 'restored.sqlite'}"
    else:
        yield from fresh_postgres()


def test_backup_during_live_gives_restores_everything_acknowledged(db_url, tmp_path):
    create_study(db_url, TOML)
    server = ServerProcess(db_url, tmp_path).start()
    givers = [Giver(server.base, n) for n in range(PARTICIPANTS)]
    try:
        for giver in givers:
            giver.start()
        wait_until(lambda: all(len(g.acked) >= 5 or g.done() for g in givers), "five gives each")
        began = time.monotonic()
        acknowledged = {id(g): sum(1 for t in list(g.acked) if t < began) for g in givers}
        live_at_backup = [g for g in givers if not g.done()]
        result = cli("backup", "--db", db_url, "--out", str(tmp_path / "backup.bin"))
        after = {id(g): len(g.acked) for g in givers}
        wait_until(lambda: all(len(g.acked) > after[id(g)] + 2 or g.done() for g in givers), "gives after the backup")
    finally:
        for giver in givers:
            giver.stop.set()
        for giver in givers:
            giver.join(timeout=15)
        server.stop()
    assert not [g.refused for g in givers if g.refused]
    assert all(acknowledged.values()), "the test needs gives acknowledged before the backup"
    assert live_at_backup, "every session ended before the backup: none was backed up mid-traffic"
    assert result["backend"] == ("sqlite" if db_url.startswith("sqlite") else "postgresql")

    kind = "sqlite" if db_url.startswith("sqlite") else "postgres"
    for target in empty_database(kind, tmp_path):
        cli("restore", str(tmp_path / "backup.bin"), "--db", target)
        restored, live = sessions_and_events(target), sessions_and_events(db_url)
        study = parse_study(TOML)
        for giver in givers:
            events = restored[giver.session_id]
            gives = sum(1 for e in events if e.type == "object_given")
            assert gives >= acknowledged[id(giver)]
            # The restored log is a prefix of the live one, and replays to the same robot.
            prefix = live[giver.session_id][:len(events)]
            assert events == prefix
            assert Session.replay(study, events).robot_digest() == Session.replay(study, prefix).robot_digest()
        # Gives went on after the backup in the sessions still running when it began.
        assert any(len(live[g.session_id]) > len(restored[g.session_id]) for g in live_at_backup)


def test_restore_refuses_a_database_that_is_not_empty(db_url, tmp_path):
    create_study(db_url, TOML)
    backup_file = tmp_path / "backup.bin"
    cli("backup", "--db", db_url, "--out", str(backup_file))
    done = subprocess.run([BABBLELAB, "restore", str(backup_file), "--db", db_url], capture_output=True, text=True)
    assert done.returncode == 2
    assert "not empty" in done.stderr and "Traceback" not in done.stderr
    assert len(sessions_and_events(db_url)) == 0 and _study_count(db_url) == 1  # nothing changed


def _study_count(url: str) -> int:
    engine = open_store(url)
    try:
        with session_factory(engine)() as db, db.begin():
            return len(repo.list_studies(db))
    finally:
        engine.dispose()


@pytest.mark.parametrize("content, problem", [
    (b"hello, not a backup", "is not a BabbleLab backup"),
    (None, "cannot read backup"),
])
def test_restore_names_a_bad_backup_file(tmp_path, content, problem):
    path = tmp_path / "backup.bin"
    if content is not None:
        path.write_bytes(content)
    target = tmp_path / "target.sqlite"
    done = subprocess.run([BABBLELAB, "restore", str(path), "--db", f"sqlite:///{target}"], capture_output=True, text=True)
    assert done.returncode == 2 and problem in done.stderr and "Traceback" not in done.stderr
    assert not target.exists()


@pytest.mark.skipif(not POSTGRES_URL, reason="BABBLELAB_TEST_POSTGRES_URL not set")
def test_a_backup_restores_only_into_its_own_kind_of_database(tmp_path):
    source = f"sqlite:///{tmp_path / 'live.sqlite'}"
    create_study(source, TOML)
    cli("backup", "--db", source, "--out", str(tmp_path / "backup.bin"))
    for target in fresh_postgres():
        done = subprocess.run([BABBLELAB, "restore", str(tmp_path / "backup.bin"), "--db", target],
                              capture_output=True, text=True)
        assert done.returncode == 2 and "is a sqlite backup" in done.stderr


def test_nightly_backups_keep_the_newest_and_touch_nothing_else(tmp_path):
    from datetime import datetime, timedelta

    from babblelab.store.backup import backup_into

    url = f"sqlite:///{tmp_path / 'live.sqlite'}"
    create_study(url, TOML)
    folder = tmp_path / "nightly"
    folder.mkdir()
    (folder / "notes.txt").write_text("the lab's own file")
    night = datetime(2026, 12, 1, 2, 0, tzinfo=UTC)
    made = [backup_into(url, folder, keep=3, now=night + timedelta(days=d))[0].path for d in range(5)]
    left = sorted(p.name for p in folder.iterdir())
    assert left == sorted([Path(p).name for p in made[-3:]] + ["notes.txt"])
    cli("restore", made[-1], "--db", f"sqlite:///{tmp_path / 'restored.sqlite'}")
    assert _study_count(f"sqlite:///{tmp_path / 'restored.sqlite'}") == 1
