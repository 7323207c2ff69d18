"""llm_calls: endpoint kind, failure flag and message, and a tag to sum one run's tokens

Revision ID: 0003_llm_call_details
Revises: 0002_job_images
Create Date: 2026-12-13
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0003_llm_call_details"
down_revision = "0002_job_images"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("llm_calls") as batch:
        batch.add_column(sa.Column("kind", sa.String(20), nullable=False, server_default="completion"))
        batch.add_column(sa.Column("ok", sa.Boolean(), nullable=False, server_default=sa.true()))
        batch.add_column(sa.Column("error", sa.Text()))
        batch.add_column(sa.Column("tag", sa.String(100)))
    op.create_index("ix_llm_calls_tag", "llm_calls", ["tag"])


def downgrade() -> None:
    op.drop_index("ix_llm_calls_tag", "llm_calls")
    with op.batch_alter_table("llm_calls") as batch:
        batch.drop_column("tag")
        batch.drop_column("error")
        batch.drop_column("ok")
        batch.drop_column("kind")
