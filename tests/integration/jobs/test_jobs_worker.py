"""Real `exemplar worker` processes: exclusivity, crash recovery, cancellation, shutdown."""

from __future__ import annotations

import collections
import json
import signal

from jobs_testing import wait_until
from sqlalchemy import func, select

from app.context import bound
from app.store.models import JobImage


def _log_lines(path):
    return [line.split() for line in path.read_text().splitlines()] if path.exists() else []


def test_two_workers_run_every_job_exactly_once(queue, workers, tmp_path):
    log = tmp_path / "runs.log"
    a, b = workers.start(), workers.start()
    ids = [queue.enqueue("sleep", {"seconds": 0.05, "log": str(log)}) for _ in range(30)]
    wait_until(lambda: all(queue.get(i)["status"] == "succeeded" for i in ids), timeout_s=120)
    starts = collections.Counter(line[1] for line in _log_lines(log) if line[0] == "start")
    assert starts == collections.Counter({i: 1 for i in ids}), "a job ran twice or not at all"
    pids = {queue.get(i)["result"]["pid"] for i in ids}
    assert pids <= {a.pid, b.pid}
    assert all(queue.get(i)["attempts"] == 1 for i in ids)


def test_sigkilled_worker_job_is_finished_by_another_with_one_result(engine, queue, workers, tmp_path):
    log = tmp_path / "runs.log"
    doomed = workers.start(lease_s=1.0)
    with bound(request_id="req-sigkill-1"):  # as the API does for the request that enqueues
        job_id = queue.enqueue("sleep", {"seconds": 3.0, "steps": 30, "log": str(log)})
    wait_until(lambda: queue.get(job_id)["progress"].get("done", 0) >= 2)
    doomed.send_signal(signal.SIGKILL)
    doomed.wait(10)
    survivor = workers.start(lease_s=1.0)
    job = wait_until(lambda: (j := queue.get(job_id))["status"] == "succeeded" and j, timeout_s=60)
    assert job["attempts"] == 2
    assert job["result"]["pid"] == survivor.pid and job["result"]["attempt"] == 2
    events = [(line[0], int(line[4])) for line in _log_lines(log)]
    assert events == [("start", doomed.pid), ("start", survivor.pid), ("end", survivor.pid)]
    assert job["images"] == ["after"]
    with engine.connect() as conn:
        rows = conn.execute(select(func.count()).select_from(JobImage.__table__)
                            .where(JobImage.job_id == job_id)).scalar()
    assert rows == 1
    # The request id followed the job into both workers' JSON logs.
    for n in (0, 1):
        records = [json.loads(line) for line in (tmp_path / f"worker-{n}.log").read_text().splitlines()
                   if line.startswith("{")]
        assert any(r.get("request_id") == "req-sigkill-1" and job_id in r["message"]
                   for r in records), n


def test_cancel_stops_a_running_job(queue, workers):
    workers.start(lease_s=0.9)
    job_id = queue.enqueue("sleep", {"seconds": 60, "steps": 600})
    wait_until(lambda: queue.get(job_id)["status"] == "running")
    queue.request_cancel(job_id)
    job = wait_until(lambda: (j := queue.get(job_id))["status"] == "cancelled" and j, timeout_s=15)
    assert job["result"] is None and job["attempts"] == 1


def test_handler_errors_fail_the_job_and_retryable_ones_retry(queue, workers):
    workers.start()
    boom = queue.enqueue("boom", {})
    flaky = queue.enqueue("flaky", {"succeed_on": 2})
    wait_until(lambda: queue.get(boom)["status"] == "failed"
               and queue.get(flaky)["status"] == "succeeded", timeout_s=60)
    error = queue.get(boom)["error"]
    assert error["type"] == "ValueError" and "boom on attempt 1" in error["message"]
    assert queue.get(boom)["attempts"] == 1
    assert queue.get(flaky)["result"] == {"attempt": 2}


def test_sigterm_lets_a_running_job_finish(queue, workers):
    proc = workers.start(grace_s=20)
    job_id = queue.enqueue("sleep", {"seconds": 1.5, "steps": 15})
    wait_until(lambda: queue.get(job_id)["status"] == "running")
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(30) == 0
    assert queue.get(job_id)["status"] == "succeeded"


def test_sigterm_hands_back_a_job_that_outlasts_the_grace(queue, workers):
    proc = workers.start(grace_s=0.3)
    job_id = queue.enqueue("sleep", {"seconds": 60, "steps": 600})
    wait_until(lambda: queue.get(job_id)["status"] == "running")
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(30) == 0
    job = queue.get(job_id)
    assert job["status"] == "queued" and job["attempts"] == 0 and job["worker_id"] is None


def test_concurrency_runs_jobs_side_by_side(queue, workers, tmp_path):
    log = tmp_path / "runs.log"
    workers.start(concurrency=3)
    ids = [queue.enqueue("sleep", {"seconds": 1.0, "steps": 10, "log": str(log)}) for _ in range(3)]
    wait_until(lambda: sum(queue.get(i)["status"] == "running" for i in ids) == 3, timeout_s=30)
    wait_until(lambda: all(queue.get(i)["status"] == "succeeded" for i in ids), timeout_s=60)
