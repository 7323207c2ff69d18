"""Indexes that answer the selection service's per-pool question (how many examples, all of
them in the pgvector column?, complexity range) without reading the pool's rows

Where the pgvector column exists only (the numpy path reads the pool anyway). See
`app.store.pgvector.STATS_INDEXES`.

Revision ID: 0009_pool_stats_indexes
Revises: 0008_hnsw_params
Create Date: 2026-12-16
"""
from __future__ import annotations

from alembic import op

revision = "0009_pool_stats_indexes"
down_revision = "0008_hnsw_params"
branch_labels = None
depends_on = None


def upgrade() -> None:
    from app.store import pgvector

    if op.get_context().as_sql:  # offline (--sql): whether the column exists is the server's
        return
    conn = op.get_bind()
    if pgvector.column_dim(conn) is not None:
        pgvector.create_stats_indexes(conn)


def downgrade() -> None:
    from app.store import pgvector

    if op.get_bind().dialect.name != "postgresql":
        return
    for name in pgvector.STATS_INDEXES:
        op.execute(f"DROP INDEX IF EXISTS {name}")
