"""The queue's guarantees, against real SQLite and PostgreSQL databases."""

from __future__ import annotations

import multiprocessing as mp
import time

from sqlalchemy import func, select

from app.jobs.queue import JobQueue, LeaseState
from app.store.db import make_engine
from app.store.models import JobImage

N_RACING_PROCESSES = 4
N_RACED_JOBS = 80


def _claim_all(db_url: str, worker_id: str, start, out) -> None:
    engine = make_engine(db_url)
    queue = JobQueue(engine)
    start.wait()
    claimed = []
    while (lease := queue.claim(worker_id, lease_s=60)) is not None:
        claimed.append(lease.job_id)
    out.put((worker_id, claimed))
    engine.dispose()


def test_racing_claimers_never_share_a_job(settings, queue):
    db_url = settings.database.url
    ids = {queue.enqueue("race", {"i": i}) for i in range(N_RACED_JOBS)}
    ctx = mp.get_context("spawn")
    start, out = ctx.Event(), ctx.Queue()
    procs = [ctx.Process(target=_claim_all, args=(db_url, f"w{i}", start, out))
             for i in range(N_RACING_PROCESSES)]
    for p in procs:
        p.start()
    start.set()
    results = [out.get(timeout=120) for _ in procs]
    for p in procs:
        p.join(30)
    claimed = [job_id for _worker, jobs in results for job_id in jobs]
    assert len(claimed) == len(set(claimed)), "a job was claimed twice"
    assert set(claimed) == ids
    for job_id in ids:
        job = queue.get(job_id)
        assert job["status"] == "running" and job["attempts"] == 1


def test_claim_takes_oldest_job_of_the_requested_kinds(queue):
    first = queue.enqueue("a", {})
    queue.enqueue("b", {})
    third = queue.enqueue("a", {})
    assert queue.claim("w", lease_s=30, kinds=["a"]).job_id == first
    assert queue.claim("w", lease_s=30, kinds=["a"]).job_id == third
    assert queue.claim("w", lease_s=30, kinds=["a"]) is None
    assert queue.claim("w", lease_s=30, kinds=[]) is None


def test_expired_lease_is_retried_with_attempt_counted(queue):
    job_id = queue.enqueue("k", {"x": 1})
    first = queue.claim("dead", lease_s=0.2)
    assert queue.claim("alive", lease_s=30) is None  # the lease still holds
    time.sleep(0.3)
    second = queue.claim("alive", lease_s=30)
    assert second.job_id == job_id and second.attempt == 2 and second.payload == {"x": 1}
    assert queue.heartbeat(first, lease_s=30) is LeaseState.LOST
    assert queue.get(job_id)["worker_id"] == "alive"


def test_heartbeats_keep_the_lease(queue):
    job_id = queue.enqueue("k", {})
    lease = queue.claim("w", lease_s=0.3)
    for _ in range(4):
        time.sleep(0.15)
        assert queue.heartbeat(lease, lease_s=0.3, progress={"tick": 1}) is LeaseState.HELD
    assert queue.claim("other", lease_s=30) is None
    assert queue.get(job_id)["progress"] == {"tick": 1}


def test_dead_workers_use_up_max_attempts_then_job_fails(queue):
    job_id = queue.enqueue("k", {}, max_attempts=2)
    for _ in range(2):
        assert queue.claim("dead", lease_s=0.1) is not None
        time.sleep(0.2)
    assert queue.claim("alive", lease_s=30) is None
    job = queue.get(job_id)
    assert job["status"] == "failed" and job["attempts"] == 2
    assert job["error"]["type"] == "LeaseExpired"


def test_stale_worker_cannot_overwrite_the_result(engine, queue):
    job_id = queue.enqueue("k", {})
    stale = queue.claim("slow", lease_s=0.1)
    time.sleep(0.2)
    current = queue.claim("fast", lease_s=30)
    assert queue.complete(current, {"by": "fast"}, images={"after": b"png-fast"})
    assert not queue.complete(stale, {"by": "slow"}, images={"after": b"png-slow"})
    assert not queue.fail(stale, {"message": "late"})
    assert not queue.complete(current, {"by": "fast again"})  # written exactly once
    job = queue.get(job_id)
    assert job["status"] == "succeeded" and job["result"] == {"by": "fast"} and job["error"] is None
    assert queue.get_image(job_id, "after") == (b"png-fast", "image/png")
    with engine.connect() as conn:
        assert conn.execute(select(func.count()).select_from(JobImage.__table__)).scalar() == 1


def test_cancel_of_a_queued_job_is_immediate(queue):
    job_id = queue.enqueue("k", {})
    assert queue.request_cancel(job_id)["status"] == "cancelled"
    assert queue.claim("w", lease_s=30) is None


def test_cancel_of_a_running_job_reaches_its_worker(queue):
    job_id = queue.enqueue("k", {})
    lease = queue.claim("w", lease_s=30)
    job = queue.request_cancel(job_id)
    assert job["status"] == "running" and job["cancel_requested"]
    assert queue.heartbeat(lease, lease_s=30) is LeaseState.CANCEL_REQUESTED
    assert queue.mark_cancelled(lease)
    assert queue.get(job_id)["status"] == "cancelled"


def test_cancelled_job_of_a_dead_worker_is_not_retried(queue):
    job_id = queue.enqueue("k", {})
    queue.claim("dead", lease_s=0.1)
    queue.request_cancel(job_id)
    time.sleep(0.2)
    assert queue.claim("alive", lease_s=30) is None
    assert queue.get(job_id)["status"] == "cancelled"


def test_retryable_failure_requeues_until_max_attempts(queue):
    job_id = queue.enqueue("k", {}, max_attempts=2)
    assert queue.fail(queue.claim("w", lease_s=30), {"message": "flaky"}, retry=True)
    assert queue.get(job_id)["status"] == "queued"
    assert queue.fail(queue.claim("w", lease_s=30), {"message": "flaky"}, retry=True)
    job = queue.get(job_id)
    assert job["status"] == "failed" and job["attempts"] == 2 and job["error"] == {"message": "flaky"}


def test_release_hands_the_job_back_without_using_an_attempt(queue):
    job_id = queue.enqueue("k", {})
    lease = queue.claim("stopping", lease_s=30)
    assert queue.release(lease)
    assert queue.get(job_id)["status"] == "queued" and queue.get(job_id)["attempts"] == 0
    again = queue.claim("next", lease_s=30)
    assert again.job_id == job_id and again.attempt == 1
    assert not queue.complete(lease, {"late": True})


def test_wait_returns_when_the_job_finishes(queue):
    job_id = queue.enqueue("k", {})
    assert queue.wait(job_id, 0.2)["status"] == "queued"
    queue.complete(queue.claim("w", lease_s=30), {"ok": True})
    started = time.monotonic()
    assert queue.wait(job_id, 10)["status"] == "succeeded"
    assert time.monotonic() - started < 1
