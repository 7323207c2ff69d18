"""SQLAlchemy 2 models. Alembic (migrations/) owns the schema; keep both in step."""

from __future__ import annotations

import uuid
from datetime import datetime
from typing import Any

from sqlalchemy import (
    JSON,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    String,
    Text,
    UniqueConstraint,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship

from app.core.clock import utcnow
from app.jobs.states import JobState


class Base(DeclarativeBase):
    pass


class Pool(Base):
    """A named, isolated set of examples with one prompt format."""

    __tablename__ = "pools"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    name: Mapped[str] = mapped_column(String(100), unique=True, nullable=False)
    domain: Mapped[str] = mapped_column(String(40), nullable=False)
    prompt_format: Mapped[str] = mapped_column(String(40), nullable=False)
    description: Mapped[str | None] = mapped_column(Text)
    # Text put before the examples when a prompt is rendered (CaP imports, SVAMP header line).
    prompt_header: Mapped[str | None] = mapped_column(Text)
    selection_params: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False, default=dict)
    # Bumped on every write to the pool's examples so in-memory caches can tell they are stale.
    version: Mapped[int] = mapped_column(Integer, nullable=False, default=0)
    # The encoder its vectors were made with (NULL until the first write); writing or
    # selecting with another is a 409 until `exemplar reembed` (app/examples/pool_embedding.py).
    embedding_model: Mapped[str | None] = mapped_column(String(200))
    embedding_dim: Mapped[int | None] = mapped_column(Integer)
    # 0011_review: whether selection waits for a curator to approve augmented examples,
    # and (python pools) what checks an answer: its expected `ans` or its tests.
    require_approval: Mapped[bool] = mapped_column(Boolean, nullable=False, default=False)
    answer_check: Mapped[str | None] = mapped_column(String(20))
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(
        DateTime(timezone=True), default=utcnow, onupdate=utcnow
    )

    examples: Mapped[list[Example]] = relationship(
        back_populates="pool", cascade="all, delete-orphan", passive_deletes=True
    )


class Example(Base):
    """One few-shot example. Embeddings are float32 little-endian blobs, written once."""

    __tablename__ = "examples"
    __table_args__ = (UniqueConstraint("pool_id", "content_hash", name="uq_example_content"),
                      Index("ix_examples_pool_review_state", "pool_id", "review_state"))

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    pool_id: Mapped[int] = mapped_column(
        ForeignKey("pools.id", ondelete="CASCADE"), nullable=False, index=True
    )
    question: Mapped[str] = mapped_column(Text, nullable=False)
    answer: Mapped[str] = mapped_column(Text, nullable=False)
    passage: Mapped[str | None] = mapped_column(Text)
    meta: Mapped[dict[str, Any]] = mapped_column("metadata", JSON, nullable=False, default=dict)
    expected_output: Mapped[Any | None] = mapped_column(JSON)
    origin: Mapped[str] = mapped_column(String(20), nullable=False, default="seed")
    parent_id: Mapped[int | None] = mapped_column(
        ForeignKey("examples.id", ondelete="SET NULL"), index=True
    )
    stage: Mapped[int | None] = mapped_column(Integer)
    iteration: Mapped[int | None] = mapped_column(Integer)
    complexity: Mapped[int] = mapped_column(Integer, nullable=False, default=0)
    concepts: Mapped[str | None] = mapped_column(Text)
    question_embedding: Mapped[bytes] = mapped_column(LargeBinary, nullable=False)
    answer_embedding: Mapped[bytes] = mapped_column(LargeBinary, nullable=False)
    concepts_embedding: Mapped[bytes | None] = mapped_column(LargeBinary)
    embedding_model: Mapped[str] = mapped_column(String(200), nullable=False)
    content_hash: Mapped[str] = mapped_column(String(64), nullable=False)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    # 0011_review: seed | pending | approved | rejected (app/examples/review.py)
    review_state: Mapped[str] = mapped_column(String(20), nullable=False, default="seed")

    pool: Mapped[Pool] = relationship(back_populates="examples")


class ExampleEvent(Base):
    """One change to an example (created, edited, approved, rejected, deleted): who, when,
    what. Kept when the example is deleted (example_id is no foreign key, so its history stays
    readable by id), gone with its pool."""

    __tablename__ = "example_events"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    pool_id: Mapped[int] = mapped_column(
        ForeignKey("pools.id", ondelete="CASCADE"), nullable=False, index=True
    )
    example_id: Mapped[int | None] = mapped_column(Integer, index=True)
    actor: Mapped[str] = mapped_column(String(200), nullable=False)
    action: Mapped[str] = mapped_column(String(20), nullable=False)
    # {field: {"from": old, "to": new}} for the fields the change touched
    changes: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False, default=dict)
    reason: Mapped[str | None] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)


class Job(Base):
    """A unit of work for `exemplar worker` (tabletop episodes, augmentation runs, …)."""

    __tablename__ = "jobs"
    __table_args__ = (Index("ix_jobs_status_created_at", "status", "created_at"),
                      Index("ix_jobs_status_finished_at", "status", "finished_at"))

    id: Mapped[str] = mapped_column(String(36), primary_key=True, default=lambda: str(uuid.uuid4()))
    kind: Mapped[str] = mapped_column(String(40), nullable=False, index=True)
    payload: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False, default=dict)
    status: Mapped[str] = mapped_column(String(20), nullable=False, default=JobState.QUEUED,
                                        index=True)
    progress: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False, default=dict)
    attempts: Mapped[int] = mapped_column(Integer, nullable=False, default=0)
    max_attempts: Mapped[int] = mapped_column(Integer, nullable=False, default=3)
    lease_expires_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    worker_id: Mapped[str | None] = mapped_column(String(100))
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    error: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    cancel_requested: Mapped[bool] = mapped_column(Boolean, nullable=False, default=False)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    finished_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    # 0006_api_keys: who enqueued it (per-key job limit) and the request it came from (logs).
    key_id: Mapped[str | None] = mapped_column(String(32), index=True)
    request_id: Mapped[str | None] = mapped_column(String(100))
    # 0010_ops_jobs_history: the enqueuing request's W3C trace context ({"traceparent": ...},
    # only when tracing is on) and the earliest time a retried job may be claimed (back-off).
    trace_context: Mapped[dict[str, str] | None] = mapped_column(JSON)
    not_before: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))


class JobAttempt(Base):
    """One attempt at a job: who ran it, when, and how it ended (`running` while it runs)."""

    __tablename__ = "job_attempts"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    job_id: Mapped[str] = mapped_column(
        ForeignKey("jobs.id", ondelete="CASCADE"), nullable=False, index=True)
    attempt: Mapped[int] = mapped_column(Integer, nullable=False)
    worker_id: Mapped[str | None] = mapped_column(String(100))
    # an AttemptOutcome (app/jobs/states.py)
    outcome: Mapped[str] = mapped_column(String(20), nullable=False)
    error: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    started_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))
    finished_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))


class ApiKey(Base):
    """An API key: only its SHA-256 is kept; `id` (also the key's visible prefix) finds it."""

    __tablename__ = "api_keys"

    id: Mapped[str] = mapped_column(String(32), primary_key=True)
    name: Mapped[str] = mapped_column(String(100), nullable=False, default="")
    scope: Mapped[str] = mapped_column(String(10), nullable=False)
    key_hash: Mapped[str] = mapped_column(String(64), nullable=False)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    revoked_at: Mapped[datetime | None] = mapped_column(DateTime(timezone=True))


class JobImage(Base):
    """A PNG a job produced (tabletop renders), written with the job's result and only then."""

    __tablename__ = "job_images"

    job_id: Mapped[str] = mapped_column(
        ForeignKey("jobs.id", ondelete="CASCADE"), primary_key=True
    )
    name: Mapped[str] = mapped_column(String(100), primary_key=True)
    content_type: Mapped[str] = mapped_column(String(100), nullable=False, default="image/png")
    data: Mapped[bytes] = mapped_column(LargeBinary, nullable=False)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)


class LlmCacheEntry(Base):
    """A cached completion, keyed by hash(model, prompt, parameters)."""

    __tablename__ = "llm_cache"

    key: Mapped[str] = mapped_column(String(64), primary_key=True)
    model: Mapped[str] = mapped_column(String(200), nullable=False)
    role: Mapped[str | None] = mapped_column(String(40))
    prompt: Mapped[str] = mapped_column(Text, nullable=False)
    params: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False, default=dict)
    response: Mapped[dict[str, Any]] = mapped_column(JSON, nullable=False)
    hits: Mapped[int] = mapped_column(Integer, nullable=False, default=0)
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)


class LlmCall(Base):
    """Token accounting: one row per LLM call made (cache hits included, flagged)."""

    __tablename__ = "llm_calls"

    id: Mapped[int] = mapped_column(Integer, primary_key=True, autoincrement=True)
    role: Mapped[str] = mapped_column(String(40), nullable=False, index=True)
    model: Mapped[str] = mapped_column(String(200), nullable=False)
    prompt_tokens: Mapped[int] = mapped_column(Integer, nullable=False, default=0)
    completion_tokens: Mapped[int] = mapped_column(Integer, nullable=False, default=0)
    latency_ms: Mapped[float] = mapped_column(nullable=False, default=0.0)
    cached: Mapped[bool] = mapped_column(Boolean, nullable=False, default=False)
    cache_key: Mapped[str | None] = mapped_column(String(64))
    created_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    # 0003_llm_call_details: which endpoint, whether it failed and why, and a free tag (a job or
    # benchmark run id) so one run's tokens can be summed.
    kind: Mapped[str] = mapped_column(String(20), nullable=False, default="completion")
    ok: Mapped[bool] = mapped_column(Boolean, nullable=False, default=True)
    error: Mapped[str | None] = mapped_column(Text)
    tag: Mapped[str | None] = mapped_column(String(100), index=True)


class WorkerRow(Base):
    """A running `exemplar worker`: what it runs and which LLM endpoint it calls (for /readyz
    and the console); refreshed at every heartbeat, removed when the worker stops."""

    __tablename__ = "workers"

    id: Mapped[str] = mapped_column(String(100), primary_key=True)
    host: Mapped[str] = mapped_column(String(255), nullable=False)
    pid: Mapped[int] = mapped_column(Integer, nullable=False)
    kinds: Mapped[list[str]] = mapped_column(JSON, nullable=False, default=list)
    concurrency: Mapped[int] = mapped_column(Integer, nullable=False, default=1)
    llm_endpoint: Mapped[str] = mapped_column(String(500), nullable=False, default="")
    started_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow)
    seen_at: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=utcnow, index=True)


class RateBucket(Base):
    """A token bucket of the rate limits (app/api/ratelimit.py), shared by every API replica on
    this database: ``key:<id>``, ``client:<address>`` (auth off), ``authfail:<address>`` (failed
    keys and console logins). A row unused for a minute is full again and may be deleted."""

    __tablename__ = "rate_buckets"

    bucket: Mapped[str] = mapped_column(String(200), primary_key=True)
    tokens: Mapped[float] = mapped_column(Float, nullable=False)
    # Seconds since the epoch (the API hosts' clocks) of the last take.
    at: Mapped[float] = mapped_column(Float, nullable=False, index=True)
    # Whether the last take got a token (read back by the same statement that took it).
    granted: Mapped[bool] = mapped_column(Boolean, nullable=False, default=True)
