"""The group-commit writer and its bulk append: checks, batching and the careful redo.

Run on SQLite and on PostgreSQL (see server_helpers.db_url).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator

import pytest
from sqlalchemy import event, text

from babblelab.session import Event
from babblelab.store import open_store, repo
from babblelab.store.db import session_factory
from babblelab.store.repo import Append, LogMoved, TokenGone
from babblelab.store.writer import GroupWriter
from babblelab.study import parse_study
from server_helpers import CheckedThread, create_study, db_url, study_toml  # noqa: F401  (db_url is a fixture)


@pytest.fixture
def store(db_url: str) -> Iterator[tuple[object, list[tuple[str, str]]]]:
    """A migrated engine and four sessions, as (session id, token hash)."""
    create_study(db_url)
    engine = open_store(db_url)
    sessions = []
    with session_factory(engine)() as db, db.begin():
        study_row = repo.study_by_slug(db, "srv")
        study = parse_study(study_toml())
        for _ in range(4):
            new = repo.open_session(db, study_row, study, repo.new_participant(db, study_row, pilot=False))
            sessions.append((new.row.id, new.row.token_hash))
    yield engine, sessions
    engine.dispose()


def _events(first: int, count: int, tag: str = "") -> list[Event]:
    return [Event(seq, "note", {"n": seq, "tag": tag}) for seq in range(first, first + count)]


def _log(engine, session_id: str) -> list[tuple[int, dict]]:
    with session_factory(engine)() as db:
        return [(e.seq, e.data) for e in repo.events_of(db, session_id)]


def test_one_call_stores_the_valid_appends_and_refuses_the_others(store):
    engine, [(a, ha), (b, _hb), (c, hc), _] = store
    with session_factory(engine)() as db, db.begin():
        repo.append_events(db, c, _events(0, 2))
    with session_factory(engine)() as db, db.begin():
        refusals = repo.append_checked(db, [
            Append(a, ha, -1, _events(0, 2)),
            Append(a, ha, 1, _events(2, 1)),         # continues the append before it in the same call
            Append(a, ha, 1, _events(2, 1, "dup")),  # read the same log end as the one before: moved
            Append(b, "0" * 64, -1, _events(0, 1)),  # no session has this token any more
            Append(b, hc, -1, _events(0, 1)),        # another session's token
            Append(c, hc, 0, _events(1, 1)),         # c's log ends at 1, not 0
            Append(c, hc, 1, _events(2, 1), updates={"status": "done"}),
        ])
    assert [type(r) for r in refusals] == [type(None), type(None), LogMoved, TokenGone, TokenGone, LogMoved, type(None)]
    assert _log(engine, a) == [(0, {"n": 0, "tag": ""}), (1, {"n": 1, "tag": ""}), (2, {"n": 2, "tag": ""})]
    assert _log(engine, b) == []
    assert [seq for seq, _ in _log(engine, c)] == [0, 1, 2]
    with session_factory(engine)() as db:
        assert db.get(repo.SessionRow, c).status == "done"
        assert db.get(repo.SessionRow, a).status == "active"


def test_an_append_must_continue_its_log_without_gaps():
    with pytest.raises(ValueError, match="without gaps"):
        Append("s", "h", 3, _events(5, 1))


def _blocked_batch(engine, writer: GroupWriter, units: list[object]) -> list[object]:
    """Submit ``units`` while the writer thread is held inside a batch, so they form the next one."""
    inside, release = threading.Event(), threading.Event()

    def hold(db):
        db.execute(text("SELECT 1"))  # a statement, so that this batch commits too
        inside.set()
        release.wait(60)  # released once the units wait; the bound only ends a hang

    holder = CheckedThread(target=writer.run, args=(hold,), name="holder")
    holder.start()
    assert inside.wait(60)
    results: list[object] = [None] * len(units)

    def submit(i: int, unit: object) -> None:
        try:
            results[i] = writer.run(unit)
        except Exception as error:  # the caller's view of its unit
            results[i] = error

    threads = [CheckedThread(target=submit, args=(i, unit), name=f"unit {i}") for i, unit in enumerate(units)]
    for thread in threads:
        thread.start()
    while writer._queue.qsize() < len(units):
        threading.Event().wait(0.005)
    release.set()
    for thread in threads + [holder]:
        thread.finish()
    return results


def test_waiting_appends_share_one_commit(store):
    engine, sessions = store
    writer = GroupWriter(engine)
    commits = []
    event.listen(engine, "commit", lambda _conn: commits.append(1))
    try:
        results = _blocked_batch(engine, writer, [Append(s, h, -1, _events(0, 3)) for s, h in sessions])
    finally:
        writer.close()
    assert results == [None] * len(sessions)
    assert len(commits) == 2  # the holder's batch, then all four appends together
    for session_id, _ in sessions:
        assert [seq for seq, _ in _log(engine, session_id)] == [0, 1, 2]


def test_a_database_error_fails_only_its_own_unit(store):
    engine, [(a, ha), (b, hb), (c, hc), (d, hd)] = store
    with session_factory(engine)() as db, db.begin():
        repo.append_events(db, c, _events(0, 1))  # c's log end is now 0
    bad = Append(b, hb, -1, [Event(0, "note", {"not json": object()})])
    writer = GroupWriter(engine)

    def failing_unit(_db):
        raise KeyError("a refused join")

    try:
        results = _blocked_batch(engine, writer, [
            Append(a, ha, -1, _events(0, 2)), bad, Append(c, hc, -1, _events(0, 1)), failing_unit,
            Append(d, hd, -1, _events(0, 1)), lambda _db: "joined"])
    finally:
        writer.close()
    assert results[0] is None and results[4] is None and results[5] == "joined"
    assert isinstance(results[1], Exception) and not isinstance(results[1], (LogMoved, TokenGone))
    assert isinstance(results[2], LogMoved)
    assert isinstance(results[3], KeyError)
    assert [seq for seq, _ in _log(engine, a)] == [0, 1]
    assert _log(engine, b) == []
    assert [seq for seq, _ in _log(engine, c)] == [0]
    assert [seq for seq, _ in _log(engine, d)] == [0]


def test_concurrent_appenders_lose_and_duplicate_nothing(store):
    engine, sessions = store
    writer = GroupWriter(engine)
    failures: list[Exception] = []

    def append_many(session_id: str, token_hash: str) -> None:
        for seq in range(25):
            try:
                writer.run(Append(session_id, token_hash, seq - 1, _events(seq, 1)))
            except Exception as error:
                failures.append(error)

    threads = [CheckedThread(target=append_many, args=pair) for pair in sessions]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.finish()
    writer.close()
    assert failures == []
    for session_id, _ in sessions:
        assert [seq for seq, _ in _log(engine, session_id)] == list(range(25))
