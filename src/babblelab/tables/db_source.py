"""``babblelab analyze sqlite:///…|postgresql+psycopg://… --study SLUG``: a study straight from the database.

The tables are built from the same rows an export writes: the store's ``build_records`` reads
each session's events and ``babblelab.export`` turns a record into trial, session and
questionnaire rows. Each cell is rendered exactly as the CSV writer renders it and typed by the
folder loader's own converter, so analysing the database and analysing its export folder see
identical tables (tested). Real sessions come first, then pilot ones (flagged), the order
``load_folder`` reads an export with a ``pilot/`` subfolder in.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd
from sqlalchemy import Engine
from sqlalchemy.engine import make_url
from sqlalchemy.exc import ArgumentError, SQLAlchemyError

from babblelab import export
from babblelab.errors import UserError
from babblelab.store import repo
from babblelab.store.db import engine_from_url, read_only_factory
from babblelab.store.export import build_records
from babblelab.tables import load


def is_database_url(source: str) -> bool:
    """Any ``scheme://`` source is taken as a database URL, so an unsupported one (``mysql://``,
    ``https://``) gets the store's "use sqlite:///FILE or postgresql+psycopg://…" answer."""
    return load.looks_like_url(source)


def load_database(url: str, study: str | None = None) -> load.StudyData:
    """One study's sessions, trials and questionnaires from a BabbleLab database."""
    engine = _open_existing(url)
    try:
        slug = _choose_study(engine, study, url)
        data = study_tables(engine, slug, source=_shown(url))
    except SQLAlchemyError as error:
        raise UserError(f"cannot read {_shown(url)} as a BabbleLab database: {_first_line(error)}") from None
    finally:
        engine.dispose()
    if data.sessions.empty:
        raise UserError(f"study {slug!r} in {_shown(url)} has no sessions yet")
    return data


def study_tables(engine: Engine, slug: str, source: str = "database") -> load.StudyData:
    """The export tables of one study (real sessions, then pilot ones), from an open engine.

    Also what the dashboard's study plots are computed from, so they match ``analyze``.
    """
    real, meta = build_records(engine, slug, pilot=False)
    pilot, _meta = build_records(engine, slug, pilot=True)
    records = real + pilot
    window, criterion = load.end_rule_of(meta["config"])
    data = load.StudyData(
        sessions=_table(records, _session_rows, export.SESSION_COLUMNS, "sessions.csv"),
        trials=_table(records, _trial_rows, export.TRIAL_COLUMNS, "trials.csv"),
        questionnaires=_table(records, _questionnaire_rows, export.QUESTIONNAIRE_COLUMNS, "questionnaires.csv"),
        source=source,
        study=slug,
        window=window,
        criterion=criterion,
    )
    return load._check_links(data)


def _open_existing(url: str) -> Engine:
    """An engine on a database that must already exist: analysing never creates or migrates one."""
    try:
        parsed = make_url(url)
    except ArgumentError:
        raise UserError(f"not a database URL: {url!r}") from None
    sqlite_file = parsed.get_backend_name() == "sqlite" and parsed.database and parsed.database != ":memory:"
    if sqlite_file and parsed.database and not Path(parsed.database).expanduser().is_file():
        raise UserError(f"no SQLite database at {parsed.database}")
    return engine_from_url(url)


def _choose_study(engine: Engine, study: str | None, url: str) -> str:
    with read_only_factory(engine)() as db, db.begin():
        present = [row.slug for row in repo.list_studies(db)]
    if not present:
        raise UserError(f"{_shown(url)} holds no studies")
    return load.choose_study(present, study, "the database", _shown(url))


def _trial_rows(record: export.SessionRecord) -> list[dict]:
    return export.trial_rows(record)


def _session_rows(record: export.SessionRecord) -> list[dict]:
    return [export.session_row(record)]


def _questionnaire_rows(record: export.SessionRecord) -> list[dict]:
    row = export.questionnaire_row(record)
    return [row] if row else []


def _table(records, rows_of, columns, name: str) -> pd.DataFrame:
    # Cells go through the CSV writer's own formatting (true/false, repr of floats, "" for
    # missing) and then the folder loader's typing, so both sources give identical frames.
    cells = [[export.cell_text(row.get(column)) for column in columns] for record in records for row in rows_of(record)]
    return load._typed(pd.DataFrame(cells, columns=list(columns), dtype=str), name)


def _shown(url: str) -> str:
    try:
        return make_url(url).render_as_string(hide_password=True)
    except ArgumentError:
        return url


def _first_line(error: Exception) -> str:
    return (str(error).strip().splitlines() or [type(error).__name__])[0]


load.register_source_loader(is_database_url, load_database)
