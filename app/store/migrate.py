"""Run Alembic migrations from code (CLI, app start, tests), safely from many replicas at once.

The migration scripts live in `migrations/` and ship inside the package (as `app/store/migrations`,
see setup.py), so `exemplar migrate`
works the same from a checkout and after `pip install .`; `alembic.ini` at the checkout root
points the `alembic` command at the same directory.

Every replica of a deployment may run `exemplar migrate` as it starts. The upgrade runs under a
lock so that exactly one of them applies each revision and the others wait, then find the schema
at head and do nothing: on PostgreSQL a transaction-scoped advisory lock taken in the very
transaction that runs the migrations (DDL is transactional there, so a waiter reads the
finished schema); on SQLite an exclusive `flock` on a file beside the database.
"""

from __future__ import annotations

import fcntl
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from alembic import command
from alembic.config import Config
from sqlalchemy import text
from sqlalchemy.engine import make_url

from app.store.db import make_engine


def _migrations_dir() -> Path:
    """The Alembic scripts: migrations/ at the top of a checkout, or app/store/migrations in an
    installed wheel (setup.py maps the one to the other)."""
    checkout = Path(__file__).resolve().parents[2] / "migrations"
    if (checkout / "env.py").is_file():
        return checkout
    return Path(__file__).resolve().parent / "migrations"


MIGRATIONS_DIR = _migrations_dir()
#: revision ids before they were all ``NNNN_topic``: a database stamped with one is moved to its
#: new name before Alembic reads it
RENAMED_REVISIONS = {
    "20261216_pgvector": "0005_pgvector",
    "20261216_api_keys": "0006_api_keys",
    "20261216_pool_embedding_model": "0007_pool_embedding_model",
    "20261216_hnsw_params": "0008_hnsw_params",
    "20261216_pool_stats_indexes": "0009_pool_stats_indexes",
}
# pg_advisory_xact_lock key: any constant bigint other applications on the database do not use
_PG_LOCK_KEY = 0x6578656D706C6172  # "exemplar"


def alembic_config(database_url: str) -> Config:
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS_DIR))
    cfg.set_main_option("sqlalchemy.url", database_url.replace("%", "%%"))
    return cfg


def upgrade(database_url: str, revision: str = "head", *,
            embedding_dim: Callable[[], int] | None = None) -> None:
    """Bring the database to `revision`; concurrent callers on one database take turns.

    `embedding_dim` gives the size of a pgvector column created where the database holds no
    vectors yet (the process's encoder's; asked only then, pgvector.DEFAULT_DIM without it).
    The migrations read it from their config's attributes, as they read the connection."""
    cfg = alembic_config(database_url)
    with _file_lock(database_url):
        engine = make_engine(database_url)
        try:
            with engine.connect() as conn:
                with conn.begin():
                    if conn.dialect.name == "postgresql":
                        conn.execute(text("SELECT pg_advisory_xact_lock(:k)"), {"k": _PG_LOCK_KEY})
                    cfg.attributes["connection"] = conn
                    cfg.attributes["embedding_dim"] = embedding_dim
                    _rename_revisions(conn)
                    command.upgrade(cfg, revision)
                    if revision == "head":
                        _late_pgvector(conn, embedding_dim)
        finally:
            engine.dispose()


def _rename_revisions(conn) -> None:
    from sqlalchemy import inspect

    if not inspect(conn).has_table("alembic_version"):
        return
    for old, new in RENAMED_REVISIONS.items():
        conn.execute(text("UPDATE alembic_version SET version_num = :new WHERE version_num = :old"),
                     {"new": new, "old": old})


@contextmanager
def _file_lock(database_url: str) -> Iterator[None]:
    """SQLite: an exclusive lock on `<database>.migrate-lock`; other backends: nothing."""
    url = make_url(database_url)
    if url.get_backend_name() != "sqlite" or not url.database or url.database == ":memory:":
        yield
        return
    lock_path = Path(url.database + ".migrate-lock")
    with open(lock_path, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)



def _late_pgvector(conn, embedding_dim: Callable[[], int] | None) -> None:
    """pgvector installed on the server after its revision ran (which then did nothing): add
    the column and index now, as that revision would have. With the column there, fill any rows
    written without it (by a process started before the column existed)."""
    from app.store import pgvector

    if conn.dialect.name != "postgresql":
        return
    dim = pgvector.column_dim(conn)
    if dim is not None:
        pgvector.backfill(conn, dim)
    elif pgvector.extension_available(conn):
        pgvector.install(conn, pgvector.new_column_dim(conn, embedding_dim))
