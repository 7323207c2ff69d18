"""The job queue: rows of the `jobs` table that the API enqueues and `exemplar worker` claims.

Life of a job::

    queued ──claim──> running ──complete──> succeeded
      │                 │ ├────fail──────> failed      (or back to queued when retryable)
      │                 │ └────cancelled─> cancelled   (the handler saw cancel_requested)
      │                 └─ lease expired (worker died) ─> claimed again, attempts + 1;
      │                                                   failed once attempts = max_attempts
      └──request_cancel──> cancelled

A worker holds a job through a `Lease` (job id, worker id, attempt number). Every write a worker
makes (heartbeat, progress, result) is an UPDATE fenced by all three, so a worker whose lease
expired and was taken over by another cannot touch the job any more: each result is written
exactly once, by the attempt that owns the job.

Claiming is one atomic UPDATE of the oldest eligible row. On PostgreSQL the row is picked with
`SELECT ... FOR UPDATE SKIP LOCKED`, so workers racing for jobs never wait on each other; on
SQLite the UPDATE runs under `BEGIN IMMEDIATE` (one writer at a time), and `RETURNING` tells the
claimer whether it won.

    queue = JobQueue(engine)
    job_id = queue.enqueue("tabletop", {"code": "say('hi')"})
    lease = queue.claim("worker-1", lease_s=30)
    queue.complete(lease, {"success": True})        # True: this attempt still owned the job
"""

from __future__ import annotations

import enum
import time
import uuid
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timedelta, timezone
from typing import Any

from sqlalchemy import Connection, Engine, and_, false, func, insert, or_, select, true, update

from app import context
from app.errors import TooManyRequests
from app.store.models import ApiKey, Job, JobImage

STATUSES = ("queued", "running", "succeeded", "failed", "cancelled")
TERMINAL_STATUSES = frozenset({"succeeded", "failed", "cancelled"})
DEFAULT_MAX_ATTEMPTS = 3

_SUMMARY_COLUMNS = ("id", "kind", "status", "progress", "attempts", "max_attempts",
                    "cancel_requested", "created_at", "started_at", "finished_at")

_jobs = Job.__table__
_images = JobImage.__table__
_keys = ApiKey.__table__


def utcnow() -> datetime:
    return datetime.now(timezone.utc)


def as_utc(value: datetime | None) -> datetime | None:
    """SQLite hands DateTime(timezone=True) back naive; every time we store is UTC."""
    if value is None or value.tzinfo is not None:
        return value
    return value.replace(tzinfo=timezone.utc)


@dataclass(frozen=True)
class Lease:
    """A worker's hold on one attempt of one job; the fence for every write it makes."""

    job_id: str
    worker_id: str
    attempt: int
    kind: str
    payload: dict[str, Any]
    max_attempts: int
    request_id: str | None = None  # the request that enqueued it (the worker's logs carry it)
    key_id: str | None = None


class LeaseState(enum.Enum):
    HELD = "held"
    CANCEL_REQUESTED = "cancel_requested"
    LOST = "lost"  # expired and taken over, or the job was finished by someone else


class JobQueue:
    """Enqueue, claim, heartbeat and finish jobs in the database behind `engine`."""

    def __init__(self, engine: Engine, *, max_active_per_key: int = 0):
        self.engine = engine
        # Queued + running jobs one API key may have (0: no limit); see `enqueue`.
        self.max_active_per_key = max_active_per_key
        self._sqlite = engine.dialect.name == "sqlite"
        self._postgres = engine.dialect.name == "postgresql"

    # --- transactions ------------------------------------------------------------------------

    @contextmanager
    def _write(self) -> Iterator[Connection]:
        with self.engine.connect() as conn:
            if self._sqlite:
                # Take SQLite's write lock up front: a deferred transaction that reads first can
                # fail to upgrade (SQLITE_BUSY) when another process writes in between.
                conn.exec_driver_sql("BEGIN IMMEDIATE")
            try:
                yield conn
            except BaseException:
                conn.rollback()
                raise
            conn.commit()

    @staticmethod
    def _fence(lease: Lease):
        return and_(
            _jobs.c.id == lease.job_id,
            _jobs.c.status == "running",
            _jobs.c.worker_id == lease.worker_id,
            _jobs.c.attempts == lease.attempt,
        )

    # --- API side ----------------------------------------------------------------------------

    def enqueue(
        self,
        kind: str,
        payload: Mapping[str, Any],
        *,
        max_attempts: int = DEFAULT_MAX_ATTEMPTS,
        job_id: str | None = None,
    ) -> str:
        """Add a queued job and return its id.

        The job remembers the API key and request id of the context it is enqueued in
        (app.context); a key that already has `max_active_per_key` jobs queued or running gets
        TooManyRequests (429). The count and the insert are one transaction that holds the
        key: SQLite's write lock, or on PostgreSQL the key's row (FOR UPDATE), so requests of one
        key reaching several API replicas at once count in turn and the limit holds.
        """
        if max_attempts < 1:
            raise ValueError("max_attempts must be >= 1")
        job_id = job_id or str(uuid.uuid4())
        key_id = context.current_key_id.get()
        with self._write() as conn:
            if key_id is not None and self.max_active_per_key > 0:
                if self._postgres:
                    conn.execute(select(_keys.c.id).where(_keys.c.id == key_id).with_for_update())
                active = conn.execute(
                    select(func.count()).select_from(_jobs).where(
                        _jobs.c.key_id == key_id, _jobs.c.status.in_(("queued", "running")))
                ).scalar_one()
                if active >= self.max_active_per_key:
                    raise TooManyRequests(
                        f"API key {key_id} has {active} jobs queued or running, the most it may "
                        f"have (EXEMPLAR_MAX_ACTIVE_JOBS_PER_KEY); wait for one to finish or "
                        "cancel one (POST /v1/jobs/{id}/cancel)")
            conn.execute(
                insert(_jobs).values(
                    id=job_id,
                    kind=kind,
                    payload=dict(payload),
                    status="queued",
                    progress={},
                    attempts=0,
                    max_attempts=max_attempts,
                    cancel_requested=False,
                    created_at=utcnow(),
                    key_id=key_id,
                    request_id=context.current_request_id.get(),
                )
            )
        return job_id

    def get(self, job_id: str) -> dict[str, Any] | None:
        """The job as plain data (timestamps UTC-aware, image names listed), or None."""
        with self.engine.connect() as conn:
            row = conn.execute(select(_jobs).where(_jobs.c.id == job_id)).mappings().first()
            if row is None:
                return None
            names = conn.execute(
                select(_images.c.name).where(_images.c.job_id == job_id).order_by(_images.c.name)
            ).scalars()
            view = dict(row)
            view["images"] = list(names)
        for key in ("created_at", "started_at", "finished_at", "lease_expires_at"):
            view[key] = as_utc(view[key])
        return view

    def list_recent(self, *, status: str | None = None, kind: str | None = None,
             limit: int = 50) -> list[dict[str, Any]]:
        """The newest jobs first (optionally of one status and kind), without their results,
        payloads or images: what a listing shows."""
        columns = [_jobs.c[name] for name in _SUMMARY_COLUMNS]
        stmt = select(*columns).order_by(_jobs.c.created_at.desc(), _jobs.c.id).limit(limit)
        if status is not None:
            stmt = stmt.where(_jobs.c.status == status)
        if kind is not None:
            stmt = stmt.where(_jobs.c.kind == kind)
        with self.engine.connect() as conn:
            rows = [dict(row) for row in conn.execute(stmt).mappings()]
        for row in rows:
            for key in ("created_at", "started_at", "finished_at"):
                row[key] = as_utc(row[key])
        return rows

    def counts(self) -> dict[str, int]:
        """Jobs per status, every status listed (0 when none)."""
        with self.engine.connect() as conn:
            found = dict(conn.execute(select(_jobs.c.status, func.count())
                                      .group_by(_jobs.c.status)).all())
        return {status: found.get(status, 0) for status in STATUSES}

    def get_image(self, job_id: str, name: str) -> tuple[bytes, str] | None:
        """(data, content type) of one stored image of a job, or None."""
        with self.engine.connect() as conn:
            row = conn.execute(
                select(_images.c.data, _images.c.content_type).where(
                    _images.c.job_id == job_id, _images.c.name == name
                )
            ).first()
        return None if row is None else (bytes(row[0]), row[1])

    def request_cancel(self, job_id: str) -> dict[str, Any] | None:
        """Cancel a job: a queued one at once, a running one when its worker next looks.

        Finished jobs are left as they are. Returns the job after the change, or None.
        """
        now = utcnow()
        with self._write() as conn:
            conn.execute(
                update(_jobs)
                .where(_jobs.c.id == job_id, _jobs.c.status == "queued")
                .values(status="cancelled", cancel_requested=True, finished_at=now)
            )
            conn.execute(
                update(_jobs)
                .where(_jobs.c.id == job_id, _jobs.c.status == "running")
                .values(cancel_requested=True)
            )
        return self.get(job_id)

    def wait(self, job_id: str, timeout_s: float, *, poll_s: float = 0.1) -> dict[str, Any] | None:
        """Poll until the job is finished or `timeout_s` has passed; return it as `get` does."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            job = self.get(job_id)
            if job is None or job["status"] in TERMINAL_STATUSES:
                return job
            left = deadline - time.monotonic()
            if left <= 0:
                return job
            time.sleep(min(poll_s, left))

    # --- worker side -------------------------------------------------------------------------

    def claim(
        self, worker_id: str, *, lease_s: float, kinds: Iterable[str] | None = None
    ) -> Lease | None:
        """Take the oldest runnable job (queued, or running with an expired lease) or None."""
        self.expire_stale()
        now = utcnow()
        runnable = or_(
            _jobs.c.status == "queued",
            and_(
                _jobs.c.status == "running",
                _jobs.c.lease_expires_at < now,
                _jobs.c.attempts < _jobs.c.max_attempts,
                _jobs.c.cancel_requested == false(),
            ),
        )
        pick = select(_jobs.c.id).where(runnable).order_by(_jobs.c.created_at).limit(1)
        kinds = list(kinds) if kinds is not None else None
        if kinds is not None:
            if not kinds:
                return None
            pick = pick.where(_jobs.c.kind.in_(kinds))
        if self._postgres:
            pick = pick.with_for_update(skip_locked=True)
        stmt = (
            update(_jobs)
            .where(_jobs.c.id == pick.scalar_subquery(), runnable)
            .values(
                status="running",
                worker_id=worker_id,
                attempts=_jobs.c.attempts + 1,
                lease_expires_at=now + timedelta(seconds=lease_s),
                started_at=func.coalesce(_jobs.c.started_at, now),
            )
            .returning(
                _jobs.c.id, _jobs.c.kind, _jobs.c.payload, _jobs.c.attempts, _jobs.c.max_attempts,
                _jobs.c.request_id, _jobs.c.key_id,
            )
        )
        with self._write() as conn:
            row = conn.execute(stmt).first()
        if row is None:
            return None
        return Lease(
            job_id=row.id,
            worker_id=worker_id,
            attempt=row.attempts,
            kind=row.kind,
            payload=row.payload or {},
            max_attempts=row.max_attempts,
            request_id=row.request_id,
            key_id=row.key_id,
        )

    def expire_stale(self) -> int:
        """Finish running jobs whose worker died and that may not run again; return how many.

        A dead worker's job is failed once it has used all its attempts, and cancelled when a
        cancel was requested; any other expired job stays `running` until `claim` retries it.
        """
        now = utcnow()
        expired = and_(_jobs.c.status == "running", _jobs.c.lease_expires_at < now)
        with self._write() as conn:
            cancelled = conn.execute(
                update(_jobs)
                .where(self._unlocked(expired, _jobs.c.cancel_requested == true()))
                .values(status="cancelled", finished_at=now, lease_expires_at=None)
            ).rowcount
            failed = conn.execute(
                update(_jobs)
                .where(self._unlocked(expired, _jobs.c.attempts >= _jobs.c.max_attempts))
                .values(
                    status="failed",
                    finished_at=now,
                    lease_expires_at=None,
                    error={
                        "type": "LeaseExpired",
                        "message": "the worker running the job stopped heartbeating, and the "
                        "job has used all its attempts",
                    },
                )
            ).rowcount
        return cancelled + failed

    def _unlocked(self, *conditions):
        """Rows matching `conditions` that no other transaction holds: on PostgreSQL, workers
        sweeping at once split the rows (SKIP LOCKED) instead of waiting on, or deadlocking
        with, each other."""
        if not self._postgres:
            return and_(*conditions)
        ids = select(_jobs.c.id).where(*conditions).with_for_update(skip_locked=True)
        return _jobs.c.id.in_(ids.scalar_subquery())

    def heartbeat(
        self, lease: Lease, *, lease_s: float, progress: Mapping[str, Any] | None = None
    ) -> LeaseState:
        """Extend the lease (and store progress, when given); tell the worker where it stands."""
        values: dict[str, Any] = {"lease_expires_at": utcnow() + timedelta(seconds=lease_s)}
        if progress is not None:
            values["progress"] = dict(progress)
        with self._write() as conn:
            row = conn.execute(
                update(_jobs)
                .where(self._fence(lease))
                .values(**values)
                .returning(_jobs.c.cancel_requested)
            ).first()
        if row is None:
            return LeaseState.LOST
        return LeaseState.CANCEL_REQUESTED if row.cancel_requested else LeaseState.HELD

    def complete(
        self,
        lease: Lease,
        result: Mapping[str, Any],
        *,
        images: Mapping[str, bytes] | None = None,
        progress: Mapping[str, Any] | None = None,
    ) -> bool:
        """Write the result (and its PNG images) once; False if this lease no longer owns it."""
        values: dict[str, Any] = {
            "status": "succeeded",
            "result": dict(result),
            "error": None,
            "finished_at": utcnow(),
            "lease_expires_at": None,
        }
        if progress is not None:
            values["progress"] = dict(progress)
        with self._write() as conn:
            if conn.execute(update(_jobs).where(self._fence(lease)).values(**values)).rowcount != 1:
                conn.rollback()
                return False
            if images:
                conn.execute(
                    insert(_images),
                    [
                        {
                            "job_id": lease.job_id,
                            "name": name,
                            "content_type": "image/png",
                            "data": bytes(data),
                            "created_at": utcnow(),
                        }
                        for name, data in images.items()
                    ],
                )
        return True

    def fail(self, lease: Lease, error: Mapping[str, Any], *, retry: bool = False) -> bool:
        """Record an error: back to the queue when `retry` and attempts remain, else failed."""
        requeue = retry and lease.attempt < lease.max_attempts
        values: dict[str, Any] = {"error": dict(error), "lease_expires_at": None}
        if requeue:
            values.update(status="queued", worker_id=None)
        else:
            values.update(status="failed", finished_at=utcnow())
        with self._write() as conn:
            return conn.execute(update(_jobs).where(self._fence(lease)).values(**values)).rowcount == 1

    def mark_cancelled(self, lease: Lease, *, result: Mapping[str, Any] | None = None) -> bool:
        """The handler stopped because a cancel was requested; record that (and any partial result)."""
        values: dict[str, Any] = {
            "status": "cancelled",
            "finished_at": utcnow(),
            "lease_expires_at": None,
        }
        if result is not None:
            values["result"] = dict(result)
        with self._write() as conn:
            return conn.execute(update(_jobs).where(self._fence(lease)).values(**values)).rowcount == 1

    def release(self, lease: Lease) -> bool:
        """Give a job back to the queue unfinished (graceful shutdown); the attempt is not counted."""
        with self._write() as conn:
            return (
                conn.execute(
                    update(_jobs)
                    .where(self._fence(lease))
                    .values(
                        status="queued",
                        worker_id=None,
                        lease_expires_at=None,
                        attempts=_jobs.c.attempts - 1,
                    )
                ).rowcount
                == 1
            )
