"""api keys: the api_keys table (hashes only); jobs remember their key and request id

Revision ID: 0006_api_keys
Revises: 0005_pgvector
Create Date: 2026-12-16
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0006_api_keys"
down_revision = "0005_pgvector"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "api_keys",
        sa.Column("id", sa.String(32), primary_key=True),
        sa.Column("name", sa.String(100), nullable=False, server_default=""),
        sa.Column("scope", sa.String(10), nullable=False),
        sa.Column("key_hash", sa.String(64), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True)),
        sa.Column("revoked_at", sa.DateTime(timezone=True)),
    )
    with op.batch_alter_table("jobs") as batch:
        batch.add_column(sa.Column("key_id", sa.String(32)))
        batch.add_column(sa.Column("request_id", sa.String(100)))
        batch.create_index("ix_jobs_key_id", ["key_id"])


def downgrade() -> None:
    with op.batch_alter_table("jobs") as batch:
        batch.drop_index("ix_jobs_key_id")
        batch.drop_column("request_id")
        batch.drop_column("key_id")
    op.drop_table("api_keys")
