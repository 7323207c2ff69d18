"""`exemplar migrate` from several replicas at once on a fresh database: every one succeeds and
the schema is applied exactly once (PostgreSQL: advisory lock; SQLite: a file lock)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from alembic.script import ScriptDirectory
from sqlalchemy import inspect, text

from app.store.db import make_engine
from app.store.migrate import alembic_config

ROOT = Path(__file__).resolve().parents[3]
REPLICAS = 4


def _migrate_all_at_once(url: str, cwd: Path) -> None:
    env = {**os.environ, "EXEMPLAR_DATABASE_URL": url,
           "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    procs = [subprocess.Popen([sys.executable, "-m", "app.cli", "migrate"], cwd=cwd, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(REPLICAS)]
    outputs = [p.communicate(timeout=240) for p in procs]
    head = ScriptDirectory.from_config(alembic_config(url)).get_current_head()
    for proc, (out, err) in zip(procs, outputs):
        assert proc.returncode == 0, err[-3000:]
        assert head in out and ("created the exemplar database" in out or "already at the latest schema" in out), out
    # Exactly one of them created it; the others found it done.
    assert sum("created the exemplar database" in out for out, _ in outputs) == 1, outputs
    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            assert conn.execute(text("SELECT version_num FROM alembic_version")).scalars().all() == [head]
            assert {"pools", "examples", "jobs", "llm_cache"} <= set(inspect(conn).get_table_names())
    finally:
        engine.dispose()


@pytest.mark.postgres
def test_concurrent_migrates_on_a_fresh_postgresql_database(tmp_path):
    from tests.conftest import PG_ADMIN_URL, REQUIRE_PG, fresh_pg_database

    try:
        url, drop = fresh_pg_database(PG_ADMIN_URL)
    except Exception as exc:  # noqa: BLE001
        if REQUIRE_PG:
            raise
        pytest.skip(f"PostgreSQL not reachable at {PG_ADMIN_URL}: {exc}")
    try:
        _migrate_all_at_once(url, tmp_path)
    finally:
        drop()


@pytest.mark.pgvector
def test_concurrent_migrates_on_a_fresh_pgvector_database(tmp_path, pgvector_server):
    from tests.conftest import fresh_pg_database

    url, drop = fresh_pg_database(pgvector_server)
    try:
        _migrate_all_at_once(url, tmp_path)
        engine = make_engine(url)
        with engine.connect() as conn:
            assert conn.execute(text("SELECT count(*) FROM pg_extension WHERE extname = 'vector'")).scalar() == 1
        engine.dispose()
    finally:
        drop()


def test_concurrent_migrates_on_a_fresh_sqlite_file(tmp_path):
    _migrate_all_at_once(f"sqlite:///{tmp_path / 'fresh.db'}", tmp_path)


@pytest.mark.pgvector
def test_later_pgvector_revisions_rebuild_the_hnsw_index_and_add_the_pool_stats_indexes(pgvector_server):
    from alembic import command

    from app.store import pgvector
    from app.store.migrate import upgrade
    from tests.conftest import fresh_pg_database

    url, drop = fresh_pg_database(pgvector_server)
    engine = make_engine(url)
    try:
        def options() -> dict[str, str]:
            with engine.connect() as conn:
                return pgvector.index_options(conn)

        def stats_indexes() -> set[str]:
            with engine.connect() as conn:
                return {n for n in pgvector.STATS_INDEXES
                        if conn.execute(text("SELECT to_regclass(:n)"), {"n": n}).scalar()}

        upgrade(url, "0007_pool_embedding_model")
        with engine.begin() as conn:  # the indexes as the earlier revisions built them
            for name in pgvector.STATS_INDEXES:
                conn.execute(text(f"DROP INDEX {name}"))
            conn.execute(text(f"DROP INDEX {pgvector.INDEX}"))
            conn.execute(text(f"CREATE INDEX {pgvector.INDEX} ON examples USING hnsw "
                              f"({pgvector.COLUMN} vector_cosine_ops)"))
        assert options() == {}
        upgrade(url)
        assert options() == {"m": "32", "ef_construction": "200"}
        assert stats_indexes() == set(pgvector.STATS_INDEXES)
        command.downgrade(alembic_config(url), "0007_pool_embedding_model")
        assert options() == {"m": "16", "ef_construction": "64"}
        assert stats_indexes() == set()
    finally:
        engine.dispose()
        drop()


def test_a_database_stamped_with_an_old_revision_id_upgrades(tmp_path):
    """Revision ids were renamed to one scheme (NNNN_topic): a database stamped before that is
    moved to the new names and upgrades to the head."""
    from sqlalchemy import text as sql

    from app.store.db import make_engine as engine_for
    from app.store.migrate import RENAMED_REVISIONS, upgrade

    url = f"sqlite:///{tmp_path / 'old.db'}"
    upgrade(url, "0009_pool_stats_indexes")
    engine = engine_for(url)
    with engine.begin() as conn:
        conn.execute(sql("UPDATE alembic_version SET version_num = '20261216_pool_stats_indexes'"))
    upgrade(url)
    with engine.connect() as conn:
        (version,) = conn.execute(sql("SELECT version_num FROM alembic_version")).one()
    engine.dispose()
    assert version not in RENAMED_REVISIONS and version[:4].isdigit()
