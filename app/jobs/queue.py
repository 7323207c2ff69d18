"""The job queue: rows of the `jobs` table that the API enqueues and `exemplar worker` claims.

Life of a job::

    queued ──claim──> running ──complete──> succeeded
      │                 │ ├────fail──────> failed      (or back to queued when retryable)
      │                 │ └────cancelled─> cancelled   (the handler saw cancel_requested)
      │                 └─ lease expired (worker died) ─> claimed again, attempts + 1;
      │                                                   failed once attempts = max_attempts
      └──request_cancel──> cancelled

    failed ──retry (POST /v1/jobs/{id}/retry)──> queued, with one more attempt allowed

Every attempt is a row of `job_attempts` (who ran it, when, how it ended, its error): a retried
job keeps the history of the attempts before. A retryable failure goes back to the queue with a
`not_before` time (exponential back-off with jitter, `retry_delay_s`), so a job that failed
because the LLM was down is not retried at once. `purge` deletes finished jobs, their images and
attempts, in batches (the worker runs it for EXEMPLAR_JOB_RETENTION_DAYS; `exemplar jobs purge`).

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
import random
import time
import uuid
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import (
    Connection,
    Engine,
    and_,
    delete,
    false,
    func,
    insert,
    or_,
    select,
    true,
    update,
)

from app import context, telemetry
from app.core.clock import as_utc, utcnow
from app.errors import TooManyRequests
from app.jobs.states import TERMINAL_STATES, AttemptOutcome, JobState
from app.store.models import ApiKey, Job, JobAttempt, JobImage

DEFAULT_MAX_ATTEMPTS = 3

_SUMMARY_COLUMNS = ("id", "kind", "status", "progress", "attempts", "max_attempts",
                    "cancel_requested", "created_at", "started_at", "finished_at")

_jobs = Job.__table__
_images = JobImage.__table__
_attempts = JobAttempt.__table__


def retry_delay_s(attempt: int, base_s: float, *, cap_s: float = 300.0,
                  rand: random.Random | None = None) -> float:
    """Seconds before attempt `attempt + 1` after attempt `attempt` failed: `base_s` doubled per
    attempt, capped at `cap_s`, with "equal jitter" (between half and all of it) so that jobs
    failed by one outage do not all come back at the same instant.

    >>> [retry_delay_s(n, 2.0, rand=random.Random(0)) <= 2.0 * 2 ** (n - 1) for n in (1, 2, 3)]
    [True, True, True]
    >>> retry_delay_s(1, 2.0, rand=random.Random(0)) >= 1.0, retry_delay_s(30, 2.0, cap_s=60) <= 60
    (True, True)
    >>> retry_delay_s(3, 0.0)
    0.0
    """
    if base_s <= 0:
        return 0.0
    full = min(cap_s, base_s * 2.0 ** max(0, attempt - 1))
    return full / 2 + (rand or random).uniform(0, full / 2)
_keys = ApiKey.__table__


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
    trace_context: dict[str, str] | None = None  # its trace (app.telemetry), when tracing is on
    claimed_at: datetime | None = None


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
            _jobs.c.status == JobState.RUNNING,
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
                        _jobs.c.key_id == key_id, _jobs.c.status.in_((JobState.QUEUED, JobState.RUNNING)))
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
                    status=JobState.QUEUED,
                    progress={},
                    attempts=0,
                    max_attempts=max_attempts,
                    cancel_requested=False,
                    created_at=utcnow(),
                    key_id=key_id,
                    request_id=context.current_request_id.get(),
                    trace_context=telemetry.inject(),
                )
            )
        return job_id

    def get(self, job_id: str) -> dict[str, Any] | None:
        """The job as plain data (timestamps UTC-aware, image names listed, its attempts in
        order as `history`), or None."""
        with self.engine.connect() as conn:
            row = conn.execute(select(_jobs).where(_jobs.c.id == job_id)).mappings().first()
            if row is None:
                return None
            names = conn.execute(
                select(_images.c.name).where(_images.c.job_id == job_id).order_by(_images.c.name)
            ).scalars()
            view = dict(row)
            view["images"] = list(names)
            attempts = conn.execute(
                select(_attempts.c.attempt, _attempts.c.worker_id, _attempts.c.outcome,
                       _attempts.c.error, _attempts.c.started_at, _attempts.c.finished_at)
                .where(_attempts.c.job_id == job_id).order_by(_attempts.c.id)
            ).mappings()
            view["history"] = [
                {**a, "started_at": as_utc(a["started_at"]), "finished_at": as_utc(a["finished_at"])}
                for a in attempts]
        for key in ("created_at", "started_at", "finished_at", "lease_expires_at", "not_before"):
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

    def counts(self) -> dict[JobState, int]:
        """Jobs per status, every status listed (0 when none)."""
        with self.engine.connect() as conn:
            found = dict(conn.execute(select(_jobs.c.status, func.count())
                                      .group_by(_jobs.c.status)).all())
        return {status: found.get(status, 0) for status in JobState}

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
                .where(_jobs.c.id == job_id, _jobs.c.status == JobState.QUEUED)
                .values(status=JobState.CANCELLED, cancel_requested=True, finished_at=now)
            )
            conn.execute(
                update(_jobs)
                .where(_jobs.c.id == job_id, _jobs.c.status == JobState.RUNNING)
                .values(cancel_requested=True)
            )
        return self.get(job_id)

    def retry(self, job_id: str) -> dict[str, Any] | None:
        """Queue a failed job once more: it may run one more attempt than it has used, at once
        (no back-off), and keeps its earlier attempts in its history. A job in any other state
        is left alone. Returns the job after the change (None: no such job)."""
        with self._write() as conn:
            conn.execute(
                update(_jobs)
                .where(_jobs.c.id == job_id, _jobs.c.status == JobState.FAILED)
                .values(status=JobState.QUEUED, max_attempts=_jobs.c.attempts + 1, worker_id=None,
                        lease_expires_at=None, finished_at=None, not_before=None,
                        cancel_requested=False, error=None, result=None)
            )
        return self.get(job_id)

    def purge(self, older_than_s: float, *, batch_size: int = 500,
              max_batches: int | None = None) -> int:
        """Delete finished jobs (succeeded, failed, cancelled) that finished more than
        `older_than_s` ago, with their images and attempts, `batch_size` jobs per transaction
        (no long lock on a busy queue); return how many jobs went."""
        if batch_size < 1:
            raise ValueError("batch_size must be >= 1")
        cutoff = utcnow() - timedelta(seconds=max(0.0, older_than_s))
        removed = batches = 0
        while max_batches is None or batches < max_batches:
            pick = (select(_jobs.c.id)
                    .where(_jobs.c.status.in_(sorted(TERMINAL_STATES)),
                           _jobs.c.finished_at < cutoff)
                    .order_by(_jobs.c.finished_at).limit(batch_size))
            if self._postgres:  # two workers purging at once split the rows
                pick = pick.with_for_update(skip_locked=True)
            with self._write() as conn:
                ids = list(conn.execute(pick).scalars())
                if ids:
                    conn.execute(delete(_images).where(_images.c.job_id.in_(ids)))
                    conn.execute(delete(_attempts).where(_attempts.c.job_id.in_(ids)))
                    conn.execute(delete(_jobs).where(_jobs.c.id.in_(ids)))
            removed += len(ids)
            batches += 1
            if len(ids) < batch_size:
                break
        return removed

    def wait(self, job_id: str, timeout_s: float, *, poll_s: float = 0.1) -> dict[str, Any] | None:
        """Poll until the job is finished or `timeout_s` has passed; return it as `get` does."""
        deadline = time.monotonic() + max(0.0, timeout_s)
        while True:
            job = self.get(job_id)
            if job is None or job["status"] in TERMINAL_STATES:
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
            and_(_jobs.c.status == JobState.QUEUED,
                 or_(_jobs.c.not_before.is_(None), _jobs.c.not_before <= now)),
            and_(
                _jobs.c.status == JobState.RUNNING,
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
                status=JobState.RUNNING,
                worker_id=worker_id,
                attempts=_jobs.c.attempts + 1,
                lease_expires_at=now + timedelta(seconds=lease_s),
                started_at=func.coalesce(_jobs.c.started_at, now),
                not_before=None,
            )
            .returning(
                _jobs.c.id, _jobs.c.kind, _jobs.c.payload, _jobs.c.attempts, _jobs.c.max_attempts,
                _jobs.c.request_id, _jobs.c.key_id, _jobs.c.trace_context,
            )
        )
        with self._write() as conn:
            row = conn.execute(stmt).first()
            if row is not None:
                if row.attempts > 1:  # one still "running" was a worker's whose lease expired
                    self._end_attempts(conn, [row.id], AttemptOutcome.LEASE_EXPIRED, now)
                conn.execute(insert(_attempts).values(
                    job_id=row.id, attempt=row.attempts, worker_id=worker_id, outcome=AttemptOutcome.RUNNING,
                    started_at=now))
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
            trace_context=row.trace_context,
            claimed_at=now,
        )

    @staticmethod
    def _end_attempts(conn: Connection, job_ids: list[str], outcome: AttemptOutcome, now: datetime, *,
                      attempt: int | None = None, error: Mapping[str, Any] | None = None) -> None:
        """Close the still-running attempt rows of these jobs (of one attempt number, if given)."""
        if not job_ids:
            return
        where = [_attempts.c.job_id.in_(job_ids), _attempts.c.outcome == AttemptOutcome.RUNNING]
        if attempt is not None:
            where.append(_attempts.c.attempt == attempt)
        conn.execute(update(_attempts).where(*where).values(
            outcome=outcome, finished_at=now, error=dict(error) if error is not None else None))

    def expire_stale(self) -> int:
        """Finish running jobs whose worker died and that may not run again; return how many.

        A dead worker's job is failed once it has used all its attempts, and cancelled when a
        cancel was requested; any other expired job stays `running` until `claim` retries it.
        """
        now = utcnow()
        expired = and_(_jobs.c.status == JobState.RUNNING, _jobs.c.lease_expires_at < now)
        error = {"type": "LeaseExpired", "message": "the worker running the job stopped "
                 "heartbeating, and the job has used all its attempts"}
        with self._write() as conn:
            cancelled = list(conn.execute(
                update(_jobs)
                .where(self._unlocked(expired, _jobs.c.cancel_requested == true()))
                .values(status=JobState.CANCELLED, finished_at=now, lease_expires_at=None)
                .returning(_jobs.c.id)
            ).scalars())
            failed = list(conn.execute(
                update(_jobs)
                .where(self._unlocked(expired, _jobs.c.attempts >= _jobs.c.max_attempts))
                .values(status=JobState.FAILED, finished_at=now, lease_expires_at=None, error=error)
                .returning(_jobs.c.id)
            ).scalars())
            self._end_attempts(conn, cancelled + failed, AttemptOutcome.LEASE_EXPIRED, now, error=error)
        return len(cancelled) + len(failed)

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
            "status": JobState.SUCCEEDED,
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
            self._end_attempts(conn, [lease.job_id], AttemptOutcome.SUCCEEDED, values["finished_at"],
                               attempt=lease.attempt)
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

    def fail(self, lease: Lease, error: Mapping[str, Any], *, retry: bool = False,
             backoff_s: float = 0.0) -> bool:
        """Record an error: back to the queue when `retry` and attempts remain (claimable again
        after `retry_delay_s(attempt, backoff_s)`), else failed."""
        requeue = retry and lease.attempt < lease.max_attempts
        now = utcnow()
        values: dict[str, Any] = {"error": dict(error), "lease_expires_at": None}
        if requeue:
            delay = retry_delay_s(lease.attempt, backoff_s)
            values.update(status=JobState.QUEUED, worker_id=None,
                          not_before=now + timedelta(seconds=delay) if delay > 0 else None)
        else:
            values.update(status=JobState.FAILED, finished_at=now)
        return self._finish(lease, values, AttemptOutcome.RETRY if requeue else AttemptOutcome.FAILED, now, error=error)

    def _finish(self, lease: Lease, values: dict[str, Any], outcome: AttemptOutcome, now: datetime, *,
                error: Mapping[str, Any] | None = None) -> bool:
        with self._write() as conn:
            if conn.execute(update(_jobs).where(self._fence(lease)).values(**values)).rowcount != 1:
                return False
            self._end_attempts(conn, [lease.job_id], outcome, now, attempt=lease.attempt,
                               error=error)
            return True

    def mark_cancelled(self, lease: Lease, *, result: Mapping[str, Any] | None = None) -> bool:
        """The handler stopped because a cancel was requested; record that (and any partial result)."""
        values: dict[str, Any] = {
            "status": JobState.CANCELLED,
            "finished_at": utcnow(),
            "lease_expires_at": None,
        }
        if result is not None:
            values["result"] = dict(result)
        return self._finish(lease, values, AttemptOutcome.CANCELLED, values["finished_at"])

    def release(self, lease: Lease) -> bool:
        """Give a job back to the queue unfinished (graceful shutdown); the attempt is not counted
        (its row in the history says `released`)."""
        return self._finish(lease, {"status": JobState.QUEUED, "worker_id": None,
                                    "lease_expires_at": None, "attempts": _jobs.c.attempts - 1},
                            AttemptOutcome.RELEASED, utcnow())
