"""Consistent backups of a live database, and putting one back.

A backup is taken while the server runs and never blocks participants for long:
- SQLite: the online backup API copies pages in steps, restarting a step when a writer
  changed the file, so the copy is one consistent snapshot (WAL included).
- PostgreSQL: ``pg_dump`` in its custom format, which reads one MVCC snapshot.

Either way the result holds every event committed before the backup began, which is the
promise the server makes when it acknowledges a give. A restore goes only into an empty
database (a restore never merges into live data), and is followed by the usual migration,
so a backup made by an older release comes back on the current schema.
"""

from __future__ import annotations

import os
import re
import shutil
import sqlite3
import subprocess
import tempfile
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from sqlalchemy import inspect
from sqlalchemy.engine import URL

from babblelab.errors import UserError
from babblelab.store.db import engine_from_url, open_store, resolve_db_url

SQLITE_MAGIC = b"SQLite format 3\x00"
PG_DUMP_MAGIC = b"PGDMP"
BACKUP_PREFIX, BACKUP_SUFFIX = "babblelab-", ".backup"
_BACKUP_NAME = re.compile(r"babblelab-\d{8}T\d{6}Z\.backup")
# Pages copied per step of the SQLite online backup; between steps writers go on.
SQLITE_PAGES_PER_STEP = 256


@dataclass(frozen=True)
class BackupResult:
    backend: str
    path: str
    bytes: int

    def as_dict(self) -> dict[str, Any]:
        return {"backend": self.backend, "path": self.path, "bytes": self.bytes}


def backup(url: str | None, out: str | Path) -> BackupResult:
    """Write a consistent backup of the database at ``url`` to ``out`` (replaced atomically)."""
    parsed = _parse(url)
    target = Path(out)
    if target.is_dir():
        raise UserError(f"--out {target} is a folder; give a file name")
    target.parent.mkdir(parents=True, exist_ok=True)
    # Written beside the target and renamed, so a crash never leaves a half backup under its name.
    fd, partial = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".partial", dir=target.parent)
    os.close(fd)
    try:
        if parsed.get_backend_name() == "sqlite":
            _sqlite_backup(_sqlite_file(parsed, must_exist=True), Path(partial))
            backend = "sqlite"
        else:
            _pg_run("pg_dump", parsed, ["--format=custom", "--no-owner", "--no-privileges", "--file", partial])
            backend = "postgresql"
        os.replace(partial, target)
    finally:
        Path(partial).unlink(missing_ok=True)
    return BackupResult(backend, str(target), target.stat().st_size)


def backup_into(url: str | None, folder: str | Path, keep: int | None = None,
                now: datetime | None = None) -> tuple[BackupResult, list[str]]:
    """A timestamped backup in ``folder``; with ``keep``, the oldest beyond the newest ``keep`` go.

    Meant for a nightly timer: names sort by time, and only files this function names are
    ever deleted, so other files in the folder are safe.
    """
    if keep is not None and keep < 1:
        raise UserError("--keep must be at least 1")
    where = Path(folder)
    stamp = (now or datetime.now(UTC)).strftime("%Y%m%dT%H%M%SZ")
    result = backup(url, where / f"{BACKUP_PREFIX}{stamp}{BACKUP_SUFFIX}")
    removed: list[str] = []
    if keep is not None:
        ours = sorted(p for p in where.iterdir() if _BACKUP_NAME.fullmatch(p.name))
        for old in ours[:-keep]:
            old.unlink()
            removed.append(str(old))
    return result, removed


def restore(url: str | None, source: str | Path) -> str:
    """Put the backup ``source`` into the EMPTY database at ``url``, then migrate it."""
    parsed = _parse(url)
    path = Path(source)
    kind = backup_kind(path)
    backend = parsed.get_backend_name()
    if kind != backend:
        raise UserError(f"{path} is a {kind} backup; it can only be restored into a {kind} database, not {backend}")
    _require_empty(parsed)
    if backend == "sqlite":
        _restore_sqlite(path, _sqlite_file(parsed, must_exist=False), parsed)
    else:
        _pg_run("pg_restore", parsed, ["--no-owner", "--no-privileges", "--single-transaction",
                                       "--exit-on-error", str(path)])
        _migrate(parsed)
    return backend


def _migrate(parsed: URL) -> None:
    open_store(parsed.render_as_string(hide_password=False)).dispose()  # bring an older backup to this schema


def backup_kind(path: Path) -> str:
    """``sqlite`` or ``postgresql``, from the file's first bytes (a clear error otherwise)."""
    try:
        with path.open("rb") as file:
            head = file.read(len(SQLITE_MAGIC))
    except OSError as error:
        raise UserError(f"cannot read backup {path}: {error.strerror or error}") from None
    if head.startswith(SQLITE_MAGIC):
        return "sqlite"
    if head.startswith(PG_DUMP_MAGIC):
        return "postgresql"
    raise UserError(f"{path} is not a BabbleLab backup (neither a SQLite file nor a pg_dump custom archive)")


def _parse(url: str | None) -> URL:
    engine = engine_from_url(resolve_db_url(url))  # validates the URL and the driver
    parsed = engine.url
    engine.dispose()
    return parsed


def _sqlite_file(parsed: URL, must_exist: bool) -> Path:
    path = Path(parsed.database or "").expanduser()
    if must_exist and not path.is_file():
        raise UserError(f"no SQLite database at {path}")
    return path


def _restore_sqlite(source: Path, target: Path, parsed: URL) -> None:
    """Copy a sound BabbleLab SQLite backup to ``target`` and migrate it; on failure no new file is left."""
    _require_sound_babblelab_sqlite(source)
    existed = target.exists()
    try:
        _sqlite_backup(source, target)
        _migrate(parsed)
    except Exception:
        if not existed:  # a half-restored database would pass for a restored one
            for leftover in (target, target.with_name(target.name + "-journal")):
                leftover.unlink(missing_ok=True)
        raise


def _require_sound_babblelab_sqlite(source: Path) -> None:
    """The online backup API copies pages as they are: a backup with damaged pages was "restored"
    without a word, and any SQLite file (another program's database) too, with our tables migrated
    in beside its own. Ours passes SQLite's quick check and has the migrations' table."""
    try:
        connection = sqlite3.connect(f"{source.resolve().as_uri()}?mode=ro", uri=True)
        try:
            problems = [row[0] for row in connection.execute("PRAGMA quick_check")]
            tables = {row[0] for row in connection.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        finally:
            connection.close()
    except sqlite3.Error as error:
        raise UserError(f"{source} is not a readable SQLite backup: {error}") from None
    if problems != ["ok"]:
        raise UserError(f"{source} is a damaged SQLite backup: {problems[0].splitlines()[-1]}")
    if "alembic_version" not in tables:
        raise UserError(f"{source} is a SQLite file but not a BabbleLab database (it has no alembic_version table)")


def _sqlite_backup(source: Path, target: Path) -> None:
    try:
        src = sqlite3.connect(source)
        try:
            dst = sqlite3.connect(target)
            try:
                src.backup(dst, pages=SQLITE_PAGES_PER_STEP)
            finally:
                dst.close()
        finally:
            src.close()
    except sqlite3.Error as error:
        raise UserError(f"SQLite backup from {source} to {target} failed: {error}") from None


def _require_empty(parsed: URL) -> None:
    if parsed.get_backend_name() == "sqlite" and not _sqlite_file(parsed, must_exist=False).exists():
        return
    engine = engine_from_url(parsed.render_as_string(hide_password=False))
    try:
        tables = inspect(engine).get_table_names()
    except Exception as error:  # unreachable server, bad credentials
        raise UserError(f"cannot open the target database: {str(error).splitlines()[0]}") from None
    finally:
        engine.dispose()
    if tables:
        raise UserError(f"the target database is not empty (it has {len(tables)} tables); "
                        "restore into a new, empty database")


def _pg_run(program: str, parsed: URL, arguments: list[str]) -> None:
    executable = shutil.which(program)
    if executable is None:
        raise UserError(f"{program} is not installed (Debian: apt-get install postgresql-client)")
    connection = ["--host", parsed.host or "localhost", "--port", str(parsed.port or 5432),
                  "--dbname", parsed.database or ""]
    if parsed.username:
        connection += ["--username", parsed.username]
    # The password goes through the environment, never the command line (visible to `ps`).
    env = {**os.environ, "PGPASSWORD": parsed.password or "", "PGCONNECT_TIMEOUT": "10"}
    done = subprocess.run([executable, *connection, "--no-password", *arguments], env=env,
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        message = (done.stderr.strip().splitlines() or [f"exit status {done.returncode}"])[-1]
        raise UserError(f"{program} failed: {message}")
