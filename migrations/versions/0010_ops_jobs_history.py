"""jobs: trace context, retry back-off, attempt history (job_attempts), index for retention

Revision ID: 0010_ops_jobs_history
Revises: 0009_pool_stats_indexes
Create Date: 2026-12-21
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0010_ops_jobs_history"
down_revision = "0009_pool_stats_indexes"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("jobs") as batch:
        batch.add_column(sa.Column("trace_context", sa.JSON))
        batch.add_column(sa.Column("not_before", sa.DateTime(timezone=True)))
        batch.create_index("ix_jobs_status_finished_at", ["status", "finished_at"])
    op.create_table(
        "job_attempts",
        sa.Column("id", sa.Integer, primary_key=True, autoincrement=True),
        sa.Column("job_id", sa.String(36), sa.ForeignKey("jobs.id", ondelete="CASCADE"),
                  nullable=False),
        sa.Column("attempt", sa.Integer, nullable=False),
        sa.Column("worker_id", sa.String(100)),
        sa.Column("outcome", sa.String(20), nullable=False),
        sa.Column("error", sa.JSON),
        sa.Column("started_at", sa.DateTime(timezone=True)),
        sa.Column("finished_at", sa.DateTime(timezone=True)),
    )
    op.create_index("ix_job_attempts_job_id", "job_attempts", ["job_id"])


def downgrade() -> None:
    op.drop_index("ix_job_attempts_job_id", table_name="job_attempts")
    op.drop_table("job_attempts")
    with op.batch_alter_table("jobs") as batch:
        batch.drop_index("ix_jobs_status_finished_at")
        batch.drop_column("not_before")
        batch.drop_column("trace_context")
