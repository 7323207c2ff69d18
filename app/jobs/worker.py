"""`exemplar worker`: claim jobs, run their handlers, keep their leases alive, finish them.

One worker process runs up to `concurrency` jobs at a time, each in a thread (the heavy work of
a tabletop job happens in a sandbox process, so threads are enough). A heartbeat thread renews
every lease each `lease_s / 3` seconds and tells a handler to stop (`ctx.cancel_event`) when its
job was cancelled or its lease was lost. SIGTERM (or Ctrl-C) stops claiming, lets running jobs
finish for `shutdown_grace_s`, then asks them to stop and gives unfinished jobs back to the
queue; a second signal skips the wait.

Between claims the worker also removes finished jobs older than `retention_s` (with their images
and attempts; `JobQueue.purge`, a bounded number of batches each `purge_interval_s`), and a
retryable failure goes back to the queue after a back-off (`retry_backoff_s`, doubled per attempt,
with jitter). Each attempt runs in a `job <kind>` span continuing the trace of the request that
enqueued it (app.telemetry; nothing when tracing is off).

    worker = Worker(JobQueue(engine), concurrency=2, lease_s=30)
    worker.install_signal_handlers()
    worker.run()
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import threading
import time
import traceback
import uuid
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from app import telemetry
from app.context import bound
from app.jobs.queue import JobQueue, Lease, LeaseState
from app.jobs.registry import (
    JobCancelled,
    JobContext,
    JobOutput,
    RetryableJobError,
    get_handler,
    import_handler_modules,
    registered_kinds,
)
from app.jobs.states import AttemptOutcome

if TYPE_CHECKING:
    from app.services import Services

log = logging.getLogger("exemplar.worker")

_TRACEBACK_CHARS = 4000


def new_worker_id() -> str:
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:6]}"


def error_info(exc: BaseException) -> dict[str, Any]:
    """An exception as the `error` JSON of a job."""
    tb = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    return {"type": type(exc).__name__, "message": str(exc), "traceback": tb[-_TRACEBACK_CHARS:]}


@dataclass
class _Running:
    lease: Lease
    ctx: JobContext
    thread: threading.Thread | None = None
    stop_reason: str | None = None  # "cancel_requested" | "lease_lost" | "shutdown"
    lock: threading.Lock = field(default_factory=threading.Lock)

    def stop(self, reason: str) -> None:
        with self.lock:
            if self.stop_reason is None or reason == "lease_lost":
                self.stop_reason = reason
        self.ctx.cancel_event.set()


class Worker:
    """Polls `queue` for jobs of the registered kinds and runs them."""

    def __init__(
        self,
        queue: JobQueue,
        *,
        worker_id: str | None = None,
        concurrency: int = 1,
        lease_s: float = 30.0,
        poll_s: float = 0.5,
        heartbeat_s: float | None = None,
        shutdown_grace_s: float = 10.0,
        kinds: Iterable[str] | None = None,
        services: Any = None,
        retry_backoff_s: float = 0.0,
        retention_s: float = 0.0,
        purge_interval_s: float = 600.0,
        purge_batch: int = 500,
        purge_max_batches: int = 20,
    ):
        if concurrency < 1:
            raise ValueError("concurrency must be >= 1")
        if lease_s <= 0 or poll_s <= 0:
            raise ValueError("lease_s and poll_s must be > 0")
        self.queue = queue
        self.worker_id = worker_id or new_worker_id()
        self.concurrency = concurrency
        self.lease_s = float(lease_s)
        self.poll_s = float(poll_s)
        self.heartbeat_s = float(heartbeat_s) if heartbeat_s else self.lease_s / 3
        self.shutdown_grace_s = float(shutdown_grace_s)
        self.kinds = list(kinds) if kinds is not None else None
        self.services = services  # handed to every handler as ctx.services
        self.retry_backoff_s = max(0.0, float(retry_backoff_s))
        self.retention_s = max(0.0, float(retention_s))  # 0: keep finished jobs
        self.purge_interval_s = max(0.1, float(purge_interval_s))
        self.purge_batch = purge_batch
        self.purge_max_batches = purge_max_batches
        self._next_purge = 0.0
        self.jobs_purged = 0
        self._slots = threading.BoundedSemaphore(concurrency)
        self._running: dict[str, _Running] = {}
        self._running_lock = threading.Lock()
        self._stopping = threading.Event()
        self._hurry = threading.Event()
        self.jobs_finished = 0

    # --- control -----------------------------------------------------------------------------

    def request_stop(self) -> None:
        if self._stopping.is_set():
            self._hurry.set()
        self._stopping.set()

    def install_signal_handlers(self) -> None:
        def _on_signal(signum: int, _frame: Any) -> None:
            log.info("worker %s: signal %s, stopping", self.worker_id, signum)
            self.request_stop()

        signal.signal(signal.SIGTERM, _on_signal)
        signal.signal(signal.SIGINT, _on_signal)

    # --- main loop ---------------------------------------------------------------------------

    def run(self, *, stop_when_idle: bool = False, max_jobs: int | None = None) -> None:
        """Claim and run jobs until stopped (or, for scripts and tests, until the queue is empty
        or `max_jobs` have been started)."""
        kinds = self.kinds if self.kinds is not None else registered_kinds()
        log.info("worker %s: kinds %s, concurrency %d, LLM %s", self.worker_id, kinds,
                 self.concurrency, self._llm_endpoint())
        self._registry("register", kinds=kinds, concurrency=self.concurrency,
                       llm_endpoint=self._llm_endpoint())
        beat = threading.Thread(target=self._heartbeat_loop, name="heartbeat", daemon=True)
        beat.start()
        started = 0
        try:
            while not self._stopping.is_set():
                if max_jobs is not None and started >= max_jobs:
                    break
                self._maybe_purge()
                if not self._slots.acquire(timeout=self.poll_s):
                    continue
                try:
                    lease = self.queue.claim(self.worker_id, lease_s=self.lease_s, kinds=kinds)
                except Exception:  # the database may be restarting; keep polling
                    log.exception("worker %s: claim failed", self.worker_id)
                    lease = None
                if lease is None:
                    self._slots.release()
                    if stop_when_idle and not self._running:
                        break
                    self._stopping.wait(self.poll_s)
                    continue
                started += 1
                self._start(lease)
        finally:
            self._shutdown()

    def _start(self, lease: Lease) -> None:
        ctx = JobContext(
            job_id=lease.job_id,
            kind=lease.kind,
            payload=lease.payload,
            attempt=lease.attempt,
            worker_id=self.worker_id,
            services=self.services,
        )
        running = _Running(lease=lease, ctx=ctx)
        ctx._report = lambda progress: self._beat(running, progress)
        running.thread = threading.Thread(
            target=self._run_job, args=(running,), name=f"job-{lease.job_id[:8]}", daemon=True
        )
        with self._running_lock:
            self._running[lease.job_id] = running
        log.info("worker %s: job %s (%s) attempt %d", self.worker_id, lease.job_id, lease.kind,
                 lease.attempt, extra={"job_id": lease.job_id, "request_id": lease.request_id})
        running.thread.start()

    def _maybe_purge(self) -> None:
        """Remove jobs past their retention, a bounded amount at a time (no claim waits long)."""
        if self.retention_s <= 0 or time.monotonic() < self._next_purge:
            return
        try:
            removed = self.queue.purge(self.retention_s, batch_size=self.purge_batch,
                                       max_batches=self.purge_max_batches)
        except Exception:  # noqa: BLE001 - the database may be restarting; jobs matter more
            log.exception("worker %s: purging old jobs failed", self.worker_id)
            removed = 0
        self.jobs_purged += removed
        more = removed >= self.purge_batch * self.purge_max_batches
        self._next_purge = time.monotonic() + (0.0 if more else self.purge_interval_s)
        if removed:
            log.info("worker %s: removed %d jobs finished over %.0f s ago", self.worker_id,
                     removed, self.retention_s)

    def _run_job(self, running: _Running) -> None:
        lease = running.lease
        try:
            # The enqueuing request's id and key follow the job into this thread's log records,
            # its trace into this thread's spans.
            with bound(request_id=lease.request_id, key_id=lease.key_id), telemetry.continued(
                    f"job {lease.kind}", lease.trace_context, {
                        "exemplar.job.id": lease.job_id, "exemplar.job.kind": lease.kind,
                        "exemplar.job.attempt": lease.attempt,
                        "exemplar.worker.id": self.worker_id,
                        "exemplar.request_id": lease.request_id}) as span:
                outcome, value = self._call_handler(running)
                telemetry.set_attributes(span, {"exemplar.job.outcome": outcome})
                if outcome in (AttemptOutcome.FAILED, AttemptOutcome.RETRY):
                    telemetry.mark_error(span, f"{value.get('type')}: {value.get('message')}")
                self._finish(running, outcome, value)
        except Exception:  # a database error while finishing: the lease expires, job retried
            log.exception("worker %s: could not record job %s", self.worker_id, lease.job_id)
        finally:
            with self._running_lock:
                self._running.pop(lease.job_id, None)
            self.jobs_finished += 1
            self._slots.release()

    def _call_handler(self, running: _Running) -> tuple[AttemptOutcome, Any]:
        try:
            out = get_handler(running.lease.kind)(running.ctx)
        except JobCancelled:
            return AttemptOutcome.CANCELLED, None
        except RetryableJobError as exc:
            return AttemptOutcome.RETRY, error_info(exc)
        except Exception as exc:
            return AttemptOutcome.FAILED, error_info(exc)
        return AttemptOutcome.SUCCEEDED, out

    def _finish(self, running: _Running, outcome: AttemptOutcome, value: Any) -> None:
        lease, q = running.lease, self.queue
        if running.stop_reason == "lease_lost":
            log.warning("worker %s: lease on job %s was lost; dropping its outcome", self.worker_id, lease.job_id)
            return
        if outcome == AttemptOutcome.SUCCEEDED:
            if isinstance(value, JobOutput):
                result, images = value.result, value.images
            else:
                result, images = (value if isinstance(value, dict) else {"value": value}), {}
            written = q.complete(lease, result, images=images)
        elif outcome == AttemptOutcome.CANCELLED:
            if running.stop_reason == "shutdown":
                written = q.release(lease)
            else:
                written = q.mark_cancelled(lease)
        else:
            written = q.fail(lease, value, retry=outcome == AttemptOutcome.RETRY, backoff_s=self.retry_backoff_s)
        if not written:
            log.warning("worker %s: job %s was taken over; outcome %s dropped", self.worker_id, lease.job_id, outcome)
        else:
            log.info("worker %s: job %s %s", self.worker_id, lease.job_id, outcome)

    # --- leases ------------------------------------------------------------------------------

    def _beat(self, running: _Running, progress: dict[str, Any] | None = None) -> None:
        state = self.queue.heartbeat(running.lease, lease_s=self.lease_s, progress=progress)
        if state is LeaseState.LOST:
            running.stop("lease_lost")
        elif state is LeaseState.CANCEL_REQUESTED:
            running.stop("cancel_requested")

    def _llm_endpoint(self) -> str:
        llm = getattr(self.services, "llm", None)
        return str(getattr(llm, "endpoint", "") or "")

    def _registry(self, action: str, **kwargs: Any) -> None:
        """Keep this worker's row in `workers` (app.jobs.presence); a failure only logs."""
        from app.jobs import presence

        try:
            getattr(presence, action)(self.queue.engine, self.worker_id, **kwargs)
        except Exception:  # noqa: BLE001 - the row is for operators; jobs matter more
            log.warning("worker %s: could not %s in the workers table", self.worker_id, action)

    def _heartbeat_loop(self) -> None:
        while True:
            self._registry("touch", llm_endpoint=self._llm_endpoint())
            with self._running_lock:
                running = list(self._running.values())
            for job in running:
                try:
                    self._beat(job)
                except Exception:
                    log.exception("worker %s: heartbeat for %s failed", self.worker_id, job.lease.job_id)
            if self._stopping.is_set() and not running:
                return
            time.sleep(self.heartbeat_s)

    def _shutdown(self) -> None:
        deadline = time.monotonic() + self.shutdown_grace_s
        while self._running and time.monotonic() < deadline and not self._hurry.is_set():
            time.sleep(0.05)
        with self._running_lock:
            left = list(self._running.values())
        for job in left:
            job.stop("shutdown")
        deadline = time.monotonic() + 5.0
        while self._running and time.monotonic() < deadline:
            time.sleep(0.05)
        with self._running_lock:
            stuck = list(self._running.values())
        for job in stuck:
            # The handler ignores its cancel event; hand the job back and let its thread die
            # with the process. Its late result would fail the fence.
            try:
                self.queue.release(job.lease)
            except Exception:
                log.exception("worker %s: could not release %s", self.worker_id, job.lease.job_id)
        self._stopping.set()
        self._registry("unregister")
        log.info("worker %s: stopped", self.worker_id)


def run_worker(services: Services, *, concurrency: int | None = None) -> None:
    """Entry point of `exemplar worker`: a worker on the services' database until SIGTERM;
    handlers get `services` (one LLM, one set of sandbox pools for every job kind)."""
    settings = services.settings
    import_handler_modules(_as_list(settings.worker.handler_modules))
    worker = Worker(
        services.queue,
        concurrency=concurrency or settings.worker.concurrency,
        lease_s=settings.worker.lease_s,
        poll_s=settings.worker.poll_s,
        shutdown_grace_s=settings.worker.shutdown_grace_s,
        services=services,
        retry_backoff_s=settings.jobs.retry_backoff_s,
        retention_s=settings.jobs.retention_days * 86400.0,
        purge_interval_s=settings.jobs.purge_interval_s,
        purge_batch=settings.jobs.purge_batch,
    )
    worker.install_signal_handlers()
    worker.run()


def _as_list(value: Any) -> list[str]:
    if isinstance(value, str):
        return [part.strip() for part in value.split(",") if part.strip()]
    return list(value or [])
