"""Engines and schema migration.

SQLite (the default, one file) runs in WAL mode with ``synchronous=FULL``: in WAL mode
NORMAL survives a killed process but may lose the last commits on power loss or an OS
crash, and the contract is that an acknowledged event is never lost, so we pay one WAL
fsync per commit. Write transactions begin with ``BEGIN IMMEDIATE`` so that a writer
takes the lock up front and waits (busy timeout) instead of failing on a lock upgrade.

PostgreSQL is selected by a ``postgresql+psycopg://`` URL; its default READ COMMITTED
isolation plus row locks (``SELECT … FOR UPDATE``) and the events' unique constraint
give the same guarantees across several server processes.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event, text
from sqlalchemy.engine import make_url
from sqlalchemy.exc import ArgumentError, NoSuchModuleError
from sqlalchemy.orm import Session as DBSession, sessionmaker

from babblelab.errors import UserError

DEFAULT_DB_URL = "sqlite:///./var/babblelab.sqlite"
SQLITE_BUSY_TIMEOUT_MS = 15_000
MIGRATIONS_DIR = Path(__file__).with_name("migrations")

# Execution option that marks a read-only unit of work: on SQLite it begins a plain
# (deferred) transaction so long admin reads such as an export do not block writers.
READ_ONLY = "babblelab_read_only"


def resolve_db_url(url: str | None) -> str:
    """The --db flag, else BABBLELAB_DATABASE_URL, else the default SQLite file."""
    return url or os.environ.get("BABBLELAB_DATABASE_URL") or DEFAULT_DB_URL


def engine_from_url(url: str | None = None, **kwargs: Any) -> Engine:
    url = resolve_db_url(url)
    try:
        parsed = make_url(url)
    except ArgumentError as error:
        raise UserError(f"not a database URL: {url!r}") from error
    backend = parsed.get_backend_name()
    try:
        if backend == "sqlite":
            return _sqlite_engine(parsed, **kwargs)
        if backend == "postgresql":
            if parsed.drivername != "postgresql+psycopg":
                raise UserError("PostgreSQL URLs must use the psycopg 3 driver: postgresql+psycopg://…")
            return create_engine(parsed, pool_pre_ping=True, pool_size=10, max_overflow=20, **kwargs)
    except NoSuchModuleError as error:
        raise UserError(f"unsupported database driver in {url!r}") from error
    raise UserError(f"unsupported database {backend!r}; use sqlite:///FILE or postgresql+psycopg://…")


def _sqlite_engine(parsed: Any, **kwargs: Any) -> Engine:
    database = parsed.database
    if not database or database == ":memory:":
        # An in-memory database is private to one connection; it cannot hold a study.
        raise UserError("SQLite needs a file: sqlite:///path/to/file.sqlite")
    Path(database).expanduser().parent.mkdir(parents=True, exist_ok=True)
    # SQLite connections are cheap; the pool must not be smaller than the server's thread pool (40).
    options = {"pool_size": 20, "max_overflow": 40, **kwargs}
    engine = create_engine(parsed, connect_args={"timeout": SQLITE_BUSY_TIMEOUT_MS / 1000}, **options)

    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # Let us issue BEGIN ourselves (pysqlite's implicit BEGIN is deferred and lazy).
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.execute("PRAGMA synchronous=FULL")
        cursor.execute(f"PRAGMA busy_timeout={SQLITE_BUSY_TIMEOUT_MS}")
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(connection: Any) -> None:
        read_only = connection.get_execution_options().get(READ_ONLY, False)
        connection.exec_driver_sql("BEGIN" if read_only else "BEGIN IMMEDIATE")

    return engine


def session_factory(engine: Engine) -> sessionmaker[DBSession]:
    return sessionmaker(engine, expire_on_commit=False)


def read_only_factory(engine: Engine) -> sessionmaker[DBSession]:
    return sessionmaker(engine.execution_options(**{READ_ONLY: True}), expire_on_commit=False)


def migrate(engine: Engine) -> None:
    """Bring the schema to the newest Alembic revision (``upgrade head``).

    Safe to call from several processes starting at once: on PostgreSQL an advisory
    lock serialises them; on SQLite the migration runs in one IMMEDIATE transaction.
    """
    from alembic import command
    from alembic.config import Config

    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS_DIR))
    with engine.begin() as connection:
        if connection.dialect.name == "postgresql":
            connection.execute(text("SELECT pg_advisory_xact_lock(4242424201)"))
        config.attributes["connection"] = connection
        command.upgrade(config, "head")


def open_store(url: str | None = None) -> Engine:
    """An engine on a migrated database: what the server and the CLI start with."""
    engine = engine_from_url(url)
    try:
        migrate(engine)
    except UserError:
        raise
    except Exception as error:  # unreachable server, bad credentials, read-only file…
        engine.dispose()
        raise UserError(f"cannot open database {engine.url.render_as_string(hide_password=True)}: {_first_line(error)}") from error
    return engine


def _first_line(error: Exception) -> str:
    return (str(error).strip().splitlines() or [type(error).__name__])[0]
