"""pgvector where the server has it: examples.question_vector vector(D) and its HNSW index

On SQLite and on a PostgreSQL without the `vector` extension this revision changes nothing (the
numpy path over the float32 blobs serves them). See app/store/pgvector.py.

Revision ID: 0005_pgvector
Revises: 0004_workers
Create Date: 2026-12-16
"""
from __future__ import annotations

from alembic import op

revision = "0005_pgvector"
down_revision = "0004_workers"
branch_labels = None
depends_on = None


def upgrade() -> None:
    from alembic import context

    from app.store import pgvector

    if op.get_context().as_sql:  # offline (--sql): it needs to ask the server; run it online
        return
    conn = op.get_bind()
    if conn.dialect.name != "postgresql":
        return
    # the migrating process's encoder's dimension, from app/store/migrate.py (or the default)
    pgvector.install(conn, pgvector.new_column_dim(conn, context.config.attributes.get("embedding_dim")))


def downgrade() -> None:
    from app.store import pgvector

    conn = op.get_bind()
    if conn.dialect.name != "postgresql":
        return
    op.execute(f"DROP INDEX IF EXISTS {pgvector.INDEX}")
    op.execute(f"ALTER TABLE examples DROP COLUMN IF EXISTS {pgvector.COLUMN}")
    pgvector.forget_dims()
