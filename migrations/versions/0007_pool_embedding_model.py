"""pools.embedding_model, pools.embedding_dim: the encoder a pool's vectors were made with

Existing pools take their examples' model and dimension (every example records its model; the
dimension is the question vector's length in float32s). An empty pool stays NULL and takes the
encoder of its first write.

Revision ID: 0007_pool_embedding_model
Revises: 0006_api_keys
Create Date: 2026-12-16
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0007_pool_embedding_model"
down_revision = "0006_api_keys"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("pools") as batch:
        batch.add_column(sa.Column("embedding_model", sa.String(200), nullable=True))
        batch.add_column(sa.Column("embedding_dim", sa.Integer(), nullable=True))
    op.execute(
        "UPDATE pools SET "
        "embedding_model = (SELECT e.embedding_model FROM examples e WHERE e.pool_id = pools.id "
        "ORDER BY e.id LIMIT 1), "
        "embedding_dim = (SELECT length(e.question_embedding) / 4 FROM examples e "
        "WHERE e.pool_id = pools.id ORDER BY e.id LIMIT 1)"
    )


def downgrade() -> None:
    with op.batch_alter_table("pools") as batch:
        batch.drop_column("embedding_dim")
        batch.drop_column("embedding_model")
