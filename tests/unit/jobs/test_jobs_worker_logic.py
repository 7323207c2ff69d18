"""The worker's bookkeeping against an in-memory queue: outcomes map to the right queue call."""

from __future__ import annotations

import threading

from app.jobs.queue import Lease, LeaseState
from app.jobs.registry import JobOutput, RetryableJobError, register_handler
from app.jobs.worker import Worker


class MemoryQueue:
    def __init__(self, kinds):
        self.pending = [Lease(f"job-{i}", "w", 1, kind, {}, 3) for i, kind in enumerate(kinds)]
        self.calls = []
        self.state = LeaseState.HELD
        self.lock = threading.Lock()
        self.backoffs = []
        self.purgeable = []  # jobs each purge call removes

    def claim(self, worker_id, *, lease_s, kinds=None):
        with self.lock:
            return self.pending.pop(0) if self.pending else None

    def heartbeat(self, lease, *, lease_s, progress=None):
        self.calls.append(("heartbeat", lease.job_id, progress))
        return self.state

    def complete(self, lease, result, *, images=None, progress=None):
        self.calls.append(("complete", lease.job_id, result, dict(images or {})))
        return True

    def fail(self, lease, error, *, retry=False, backoff_s=0.0):
        self.calls.append(("fail", lease.job_id, error["type"], retry))
        self.backoffs.append(backoff_s)
        return True

    def purge(self, older_than_s, *, batch_size, max_batches):
        self.calls.append(("purge", older_than_s, batch_size, max_batches))
        return self.purgeable.pop(0) if self.purgeable else 0

    def mark_cancelled(self, lease, *, result=None):
        self.calls.append(("cancelled", lease.job_id))
        return True

    def release(self, lease):
        self.calls.append(("release", lease.job_id))
        return True


@register_handler("unit-ok")
def _ok(ctx):
    ctx.report_progress({"done": 1})
    return JobOutput({"ok": True}, {"after": b"png"})


@register_handler("unit-error")
def _error(ctx):
    raise RuntimeError("bad program")


@register_handler("unit-retry")
def _retry(ctx):
    raise RetryableJobError("llm down")


def _finished(queue, name):
    return [c for c in queue.calls if c[0] == name]


def test_outcomes_map_to_complete_fail_and_retry():
    queue = MemoryQueue(["unit-ok", "unit-error", "unit-retry"])
    Worker(queue, poll_s=0.01, lease_s=5).run(stop_when_idle=True)
    assert ("complete", "job-0", {"ok": True}, {"after": b"png"}) in queue.calls
    assert ("heartbeat", "job-0", {"done": 1}) in queue.calls
    assert ("fail", "job-1", "RuntimeError", False) in queue.calls
    assert ("fail", "job-2", "RetryableJobError", True) in queue.calls


def test_lost_lease_drops_the_outcome():
    register_handler("unit-waits", lambda ctx: (ctx.report_progress({}), ctx.raise_if_cancelled(), {"late": 1})[-1])
    queue = MemoryQueue(["unit-waits"])
    queue.state = LeaseState.LOST
    Worker(queue, poll_s=0.01, lease_s=5).run(stop_when_idle=True)
    assert not _finished(queue, "complete") and not _finished(queue, "cancelled")


def test_cancel_request_ends_as_cancelled():
    register_handler("unit-cancellable", lambda ctx: (ctx.report_progress({}), ctx.raise_if_cancelled())[-1])
    queue = MemoryQueue(["unit-cancellable"])
    queue.state = LeaseState.CANCEL_REQUESTED
    Worker(queue, poll_s=0.01, lease_s=5).run(stop_when_idle=True)
    assert _finished(queue, "cancelled") == [("cancelled", "job-0")]


def test_retryable_failures_go_back_with_the_workers_back_off():
    queue = MemoryQueue(["unit-retry", "unit-error"])
    Worker(queue, poll_s=0.01, lease_s=5, retry_backoff_s=7.5).run(stop_when_idle=True)
    assert queue.backoffs == [7.5, 7.5]


def test_retention_purges_in_bounded_rounds_and_only_when_set():
    queue = MemoryQueue([])
    Worker(queue, poll_s=0.01, lease_s=5).run(stop_when_idle=True)
    assert not _finished(queue, "purge")  # no retention: nothing is ever removed

    queue = MemoryQueue(["unit-ok"])
    queue.purgeable = [2 * 3, 1]  # a full round (2 batches of 3), then the rest
    worker = Worker(queue, poll_s=0.01, lease_s=5, retention_s=86400, purge_batch=3,
                    purge_max_batches=2, purge_interval_s=3600)
    worker.run(stop_when_idle=True)
    # a full round comes back at once; after a short one the worker waits for the interval
    assert _finished(queue, "purge") == [("purge", 86400, 3, 2), ("purge", 86400, 3, 2)]
    assert worker.jobs_purged == 7
