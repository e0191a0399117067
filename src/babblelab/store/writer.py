"""Group commit: many small write transactions share one commit.

A single writer thread takes every write unit that is waiting, runs each in its own
SAVEPOINT inside one transaction, commits once, and only then wakes the callers. So every
caller still replies only after its events are durable, a failing unit (a 4xx, a unique
violation, a moved log) rolls back alone, and throughput grows with load instead of
queueing behind commits.

Why: SQLite admits one writer at a time and, with ``synchronous=FULL``, every commit
fsyncs the WAL; waiting writers would poll SQLite's busy handler (sleeps of up to 100 ms).
On PostgreSQL, measured with bench/serve.py at N = 200 on this 2-core machine, batching
beat one transaction per request thread (p99 about 200 ms against 600-750 ms) because it
cuts commits, round trips and GIL hand-offs between 40 request threads. The units are
small (the engine works outside the transaction, see babblelab.server.live). Across
processes on PostgreSQL, two batches that lock the same two sessions in opposite order
can deadlock; PostgreSQL then fails one unit, which is retried from the log.
"""

from __future__ import annotations

import logging
import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any, TypeVar

from sqlalchemy import Engine
from sqlalchemy.orm import Session as DBSession

from babblelab.store.db import session_factory

T = TypeVar("T")
log = logging.getLogger("babblelab.store")
MAX_BATCH = 128


class GroupWriter:
    """Units from any thread, committed in batches by one writer thread."""

    def __init__(self, engine: Engine, max_batch: int = MAX_BATCH):
        self._factory = session_factory(engine)
        self._queue: queue.SimpleQueue[tuple[Callable[[DBSession], Any], Future[Any]] | None] = queue.SimpleQueue()
        self._max_batch = max_batch
        self._thread = threading.Thread(target=self._loop, name="babblelab-group-commit", daemon=True)
        self._thread.start()

    def run(self, unit: Callable[[DBSession], T]) -> T:
        """Run ``unit(db)`` in a savepoint of the next batch; returns once that batch is committed."""
        if threading.current_thread() is self._thread:
            raise RuntimeError("a unit of work may not submit another one")
        future: Future[T] = Future()
        self._queue.put((unit, future))
        return future.result()

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join(timeout=10)

    def _loop(self) -> None:
        while True:
            first = self._queue.get()
            if first is None:
                return
            batch = [first]
            while len(batch) < self._max_batch:
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
                if item is None:
                    self._queue.put(None)  # finish this batch, then stop
                    break
                batch.append(item)
            self._commit(batch)

    def _commit(self, batch: list[tuple[Callable[[DBSession], Any], Future[Any]]]) -> None:
        results: list[tuple[Future[Any], Any]] = []
        failures: list[tuple[Future[Any], BaseException]] = []
        try:
            with self._factory() as db, db.begin():
                for unit, future in batch:
                    try:
                        with db.begin_nested():  # SAVEPOINT: a failing unit leaves the others intact
                            results.append((future, unit(db)))
                    except Exception as error:
                        failures.append((future, error))
        except Exception as error:  # the commit itself failed: nothing in this batch is durable
            log.warning("group commit of %d units failed: %s", len(batch), error)
            for future, _ in results:
                future.set_exception(error)
            results = []
        for future, result in results:
            future.set_result(result)
        for future, failure in failures:
            future.set_exception(failure)


def writer_for(engine: Engine) -> GroupWriter:
    return GroupWriter(engine)
