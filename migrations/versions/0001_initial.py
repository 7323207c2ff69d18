"""pools, examples, jobs, llm cache and call accounting

Revision ID: 0001_initial
Revises:
Create Date: 2026-12-13
"""
from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0001_initial"
down_revision = None
branch_labels = None
depends_on = None

TZ = sa.DateTime(timezone=True)


def upgrade() -> None:
    op.create_table(
        "pools",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("name", sa.String(100), nullable=False, unique=True),
        sa.Column("domain", sa.String(40), nullable=False),
        sa.Column("prompt_format", sa.String(40), nullable=False),
        sa.Column("description", sa.Text()),
        sa.Column("prompt_header", sa.Text()),
        sa.Column("selection_params", sa.JSON(), nullable=False),
        sa.Column("version", sa.Integer(), nullable=False, server_default="0"),
        sa.Column("created_at", TZ),
        sa.Column("updated_at", TZ),
    )
    op.create_table(
        "examples",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("pool_id", sa.Integer(), sa.ForeignKey("pools.id", ondelete="CASCADE"),
                  nullable=False),
        sa.Column("question", sa.Text(), nullable=False),
        sa.Column("answer", sa.Text(), nullable=False),
        sa.Column("passage", sa.Text()),
        sa.Column("metadata", sa.JSON(), nullable=False),
        sa.Column("expected_output", sa.JSON()),
        sa.Column("origin", sa.String(20), nullable=False),
        sa.Column("parent_id", sa.Integer(), sa.ForeignKey("examples.id", ondelete="SET NULL")),
        sa.Column("stage", sa.Integer()),
        sa.Column("iteration", sa.Integer()),
        sa.Column("complexity", sa.Integer(), nullable=False),
        sa.Column("concepts", sa.Text()),
        sa.Column("question_embedding", sa.LargeBinary(), nullable=False),
        sa.Column("answer_embedding", sa.LargeBinary(), nullable=False),
        sa.Column("concepts_embedding", sa.LargeBinary()),
        sa.Column("embedding_model", sa.String(200), nullable=False),
        sa.Column("content_hash", sa.String(64), nullable=False),
        sa.Column("created_at", TZ),
        sa.UniqueConstraint("pool_id", "content_hash", name="uq_example_content"),
    )
    op.create_index("ix_examples_pool_id", "examples", ["pool_id"])
    op.create_index("ix_examples_parent_id", "examples", ["parent_id"])
    op.create_table(
        "jobs",
        sa.Column("id", sa.String(36), primary_key=True),
        sa.Column("kind", sa.String(40), nullable=False),
        sa.Column("payload", sa.JSON(), nullable=False),
        sa.Column("status", sa.String(20), nullable=False),
        sa.Column("progress", sa.JSON(), nullable=False),
        sa.Column("attempts", sa.Integer(), nullable=False, server_default="0"),
        sa.Column("max_attempts", sa.Integer(), nullable=False, server_default="3"),
        sa.Column("lease_expires_at", TZ),
        sa.Column("worker_id", sa.String(100)),
        sa.Column("result", sa.JSON()),
        sa.Column("error", sa.JSON()),
        sa.Column("cancel_requested", sa.Boolean(), nullable=False, server_default=sa.false()),
        sa.Column("created_at", TZ),
        sa.Column("started_at", TZ),
        sa.Column("finished_at", TZ),
    )
    op.create_index("ix_jobs_kind", "jobs", ["kind"])
    op.create_index("ix_jobs_status", "jobs", ["status"])
    op.create_table(
        "llm_cache",
        sa.Column("key", sa.String(64), primary_key=True),
        sa.Column("model", sa.String(200), nullable=False),
        sa.Column("role", sa.String(40)),
        sa.Column("prompt", sa.Text(), nullable=False),
        sa.Column("params", sa.JSON(), nullable=False),
        sa.Column("response", sa.JSON(), nullable=False),
        sa.Column("hits", sa.Integer(), nullable=False, server_default="0"),
        sa.Column("created_at", TZ),
    )
    op.create_table(
        "llm_calls",
        sa.Column("id", sa.Integer(), primary_key=True, autoincrement=True),
        sa.Column("role", sa.String(40), nullable=False),
        sa.Column("model", sa.String(200), nullable=False),
        sa.Column("prompt_tokens", sa.Integer(), nullable=False),
        sa.Column("completion_tokens", sa.Integer(), nullable=False),
        sa.Column("latency_ms", sa.Float(), nullable=False),
        sa.Column("cached", sa.Boolean(), nullable=False),
        sa.Column("cache_key", sa.String(64)),
        sa.Column("created_at", TZ),
    )
    op.create_index("ix_llm_calls_role", "llm_calls", ["role"])


def downgrade() -> None:
    op.drop_index("ix_llm_calls_role", "llm_calls")
    op.drop_table("llm_calls")
    op.drop_table("llm_cache")
    op.drop_index("ix_jobs_status", "jobs")
    op.drop_index("ix_jobs_kind", "jobs")
    op.drop_table("jobs")
    op.drop_index("ix_examples_parent_id", "examples")
    op.drop_index("ix_examples_pool_id", "examples")
    op.drop_table("examples")
    op.drop_table("pools")
