"""The pgvector HNSW index rebuilt with m 32, ef_construction 200 (pgvector's defaults, 16 and
64, lose whole families of near-copies; see app/store/pgvector.py)

Only where the column exists (PostgreSQL with pgvector); elsewhere nothing changes. The rebuild
reads every indexed row (16 s for 21k rows of 384 floats on two cores); pgvector builds fastest
when the graph fits in maintenance_work_mem.

Revision ID: 0008_hnsw_params
Revises: 0007_pool_embedding_model
Create Date: 2026-12-16
"""
from __future__ import annotations

from alembic import op

revision = "0008_hnsw_params"
down_revision = "0007_pool_embedding_model"
branch_labels = None
depends_on = None


def _rebuild(**params: int) -> None:
    from app.store import pgvector

    if op.get_context().as_sql:  # offline (--sql): whether the column exists is the server's
        return
    conn = op.get_bind()
    if pgvector.column_dim(conn) is None:
        return
    op.execute(f"DROP INDEX IF EXISTS {pgvector.INDEX}")
    pgvector.create_index(conn, **params)


def upgrade() -> None:
    _rebuild()


def downgrade() -> None:
    _rebuild(m=16, ef_construction=64)
