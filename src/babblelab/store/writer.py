"""Group commit: many small write transactions share one commit (one fsync).

SQLite admits one writer at a time and, with ``synchronous=FULL``, every commit costs
an fsync of the WAL (milliseconds on ordinary disks), which caps a server at a few
hundred commits a second however fast the rest is. A single writer thread takes every
write that is waiting, runs each in its own SAVEPOINT inside one transaction, commits
once, and only then wakes the callers. So every caller still replies only after its
events are durable, a failing unit (a 4xx, a unique violation) rolls back alone, and
throughput grows with load instead of queueing behind fsyncs. Waiting writers no longer
poll SQLite's busy handler either (it sleeps up to 100 ms between tries).

PostgreSQL commits concurrent transactions in parallel (and groups their WAL flushes
itself), so there each unit runs directly in its own transaction.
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


class DirectWriter:
    """Each unit in its own transaction (PostgreSQL)."""

    def __init__(self, engine: Engine):
        self._factory = session_factory(engine)

    def run(self, unit: Callable[[DBSession], T]) -> T:
        with self._factory() as db, db.begin():
            return unit(db)

    def close(self) -> None:
        pass


class GroupWriter:
    """Units from any thread, committed in batches by one writer thread (SQLite)."""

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


def writer_for(engine: Engine) -> DirectWriter | GroupWriter:
    # Measured: grouping PostgreSQL writes on one thread was slower than parallel transactions.
    return GroupWriter(engine) if engine.dialect.name == "sqlite" else DirectWriter(engine)
