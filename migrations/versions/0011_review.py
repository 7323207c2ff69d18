"""Review loop: examples.review_state, pools.require_approval and pools.answer_check, and the
example_events table (every change to an example: who, when, what; kept after the example is
deleted, dropped with its pool)

Existing seed examples become `seed`; existing augmented ones `pending` (nobody reviewed them;
a pool selects pending examples unless it requires approval, so nothing changes for them).

Revision ID: 0011_review
Revises: 0010_ops_jobs_history
Create Date: 2026-12-21
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0011_review"
down_revision = "0010_ops_jobs_history"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("pools") as batch:
        batch.add_column(sa.Column("require_approval", sa.Boolean(), nullable=False,
                                   server_default=sa.false()))
        batch.add_column(sa.Column("answer_check", sa.String(20), nullable=True))
    with op.batch_alter_table("examples") as batch:
        batch.add_column(sa.Column("review_state", sa.String(20), nullable=False,
                                   server_default="seed"))
    op.execute("UPDATE examples SET review_state = 'pending' WHERE origin = 'augmented'")
    op.create_index("ix_examples_pool_review_state", "examples", ["pool_id", "review_state"])
    op.create_table(
        "example_events",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("pool_id", sa.Integer(), sa.ForeignKey("pools.id", ondelete="CASCADE"),
                  nullable=False),
        sa.Column("example_id", sa.Integer(), nullable=True),  # no FK: history outlives it
        sa.Column("actor", sa.String(200), nullable=False),
        sa.Column("action", sa.String(20), nullable=False),
        sa.Column("changes", sa.JSON(), nullable=False),
        sa.Column("reason", sa.Text(), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=True),
    )
    op.create_index("ix_example_events_pool_id", "example_events", ["pool_id"])
    op.create_index("ix_example_events_example_id", "example_events", ["example_id"])


def downgrade() -> None:
    op.drop_index("ix_example_events_example_id", table_name="example_events")
    op.drop_index("ix_example_events_pool_id", table_name="example_events")
    op.drop_table("example_events")
    op.drop_index("ix_examples_pool_review_state", table_name="examples")
    with op.batch_alter_table("examples") as batch:
        batch.drop_column("review_state")
    with op.batch_alter_table("pools") as batch:
        batch.drop_column("answer_check")
        batch.drop_column("require_approval")
