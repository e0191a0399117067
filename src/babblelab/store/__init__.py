"""Durable store of live studies: SQLAlchemy models, Alembic migrations, repository functions.

``open_store(url)`` gives a migrated engine; ``repo`` holds the queries.
"""

from babblelab.store.db import DEFAULT_DB_URL, engine_from_url, migrate, open_store, resolve_db_url

__all__ = ["DEFAULT_DB_URL", "engine_from_url", "migrate", "open_store", "resolve_db_url"]
