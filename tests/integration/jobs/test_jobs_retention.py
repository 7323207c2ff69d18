"""Retention, purge, retry and back-off, through the API and the CLI, with real workers, on
SQLite and PostgreSQL."""

from __future__ import annotations

import os
import subprocess
import sys
from datetime import timedelta

import httpx
import pytest
from jobs_fake_handlers import tiny_png
from jobs_testing import wait_until

from app.core.clock import as_utc

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
CLI = "import sys; from app.cli import main; sys.exit(main(sys.argv[1:]))"


def exemplar(db_url: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "EXEMPLAR_DATABASE_URL": db_url, "PYTHONPATH": ROOT}
    return subprocess.run([sys.executable, "-c", CLI, *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=120)


@pytest.fixture
def http(live_url):
    with httpx.Client(base_url=live_url, timeout=60) as client:
        yield client


def finished_with_image(queue, kind: str = "sleep") -> str:
    job_id = queue.enqueue(kind, {})
    lease = queue.claim("w", lease_s=30)
    assert lease is not None and lease.job_id == job_id
    assert queue.complete(lease, {"ok": True}, images={"after": tiny_png()})
    return job_id


def test_purge_removes_old_finished_jobs_and_their_images_only(http, queue, settings):
    old = finished_with_image(queue)
    waiting = queue.enqueue("sleep", {})
    assert http.get(f"/v1/jobs/{old}/images/after").status_code == 200

    kept = exemplar(settings.database.url, "jobs", "purge", "--older-than", "1d")
    assert kept.returncode == 0, kept.stderr
    assert "removed 0 finished jobs" in kept.stdout
    assert http.get(f"/v1/jobs/{old}").status_code == 200

    done = exemplar(settings.database.url, "jobs", "purge", "--older-than", "0s")
    assert done.returncode == 0, done.stderr
    assert "removed 1 finished job " in done.stdout
    assert http.get(f"/v1/jobs/{old}").status_code == 404
    image = http.get(f"/v1/jobs/{old}/images/after")
    assert image.status_code == 404 and image.json()["field"] == "job_id"
    assert http.get(f"/v1/jobs/{waiting}").json()["status"] == "queued"  # not finished: kept

    bad = exemplar(settings.database.url, "jobs", "purge", "--older-than", "soon")
    assert bad.returncode == 2 and "--older-than" in bad.stderr


def test_purge_goes_in_batches(queue):
    ids = [finished_with_image(queue) for _ in range(5)]
    assert queue.purge(0, batch_size=2, max_batches=1) == 2
    assert queue.purge(0, batch_size=2) == 3
    assert all(queue.get(job_id) is None for job_id in ids)


def test_a_worker_removes_jobs_past_the_retention(http, queue, workers):
    old = finished_with_image(queue)
    # 1e-5 days is 0.864 s; the worker looks every 0.2 s
    workers.start(extra_env={"EXEMPLAR_JOB_RETENTION_DAYS": "0.00001",
                             "EXEMPLAR_JOB_PURGE_INTERVAL_S": "0.2"})
    wait_until(lambda: http.get(f"/v1/jobs/{old}").status_code == 404, 60)
    assert http.get(f"/v1/jobs/{old}/images/after").status_code == 404
    fresh = queue.enqueue("sleep", {"seconds": 0})  # run by the worker, then purged in turn
    wait_until(lambda: http.get(f"/v1/jobs/{fresh}").status_code == 404, 60)


def test_a_failed_job_retried_over_http_runs_once_more_and_keeps_its_history(http, queue, workers):
    # fails on attempt 1 (its only one), succeeds on attempt 2
    job_id = queue.enqueue("flaky", {"succeed_on": 2}, max_attempts=1)
    workers.start()
    failed = wait_until(lambda: (j := http.get(f"/v1/jobs/{job_id}").json())["status"] == "failed"
                        and j, 60)
    assert failed["attempts"] == 1 and failed["error"]["type"] == "RetryableJobError"
    [first] = failed["history"]
    assert first["outcome"] == "failed" and first["attempt"] == 1
    assert "attempt 1" in first["error"]["message"]

    response = http.post(f"/v1/jobs/{job_id}/retry")
    assert response.status_code == 200, response.text
    assert response.json()["status"] in ("queued", "running", "succeeded")
    assert response.json()["max_attempts"] == 2

    done = http.get(f"/v1/jobs/{job_id}", params={"wait_s": 30}).json()
    assert done["status"] == "succeeded" and done["result"] == {"attempt": 2}
    assert done["attempts"] == 2 and done["error"] is None
    assert [(a["attempt"], a["outcome"]) for a in done["history"]] == [(1, "failed"), (2, "succeeded")]
    assert done["history"][0]["error"]["message"] == first["error"]["message"]
    assert all(a["worker_id"] and a["started_at"] and a["finished_at"] for a in done["history"])

    again = http.post(f"/v1/jobs/{job_id}/retry")
    assert again.status_code == 409 and "succeeded" in again.json()["detail"]
    missing = http.post("/v1/jobs/nope/retry")
    assert missing.status_code == 404 and missing.json()["field"] == "job_id"


def test_a_retryable_failure_waits_its_back_off(http, queue, workers):
    job_id = queue.enqueue("flaky", {"succeed_on": 2}, max_attempts=2)
    workers.start(extra_env={"EXEMPLAR_JOB_RETRY_BACKOFF_S": "1.0"})
    waiting = wait_until(lambda: (j := http.get(f"/v1/jobs/{job_id}").json())["not_before"] and j, 60)
    assert waiting["status"] == "queued" and waiting["history"][0]["outcome"] == "retry"
    failed_at = as_utc(_time(waiting["history"][0]["finished_at"]))
    not_before = _time(waiting["not_before"])
    # between half and all of the first back-off (1 s) after the failure
    assert timedelta(seconds=0.5) <= not_before - failed_at <= timedelta(seconds=1.01)
    done = http.get(f"/v1/jobs/{job_id}", params={"wait_s": 30}).json()
    assert done["status"] == "succeeded" and done["not_before"] is None
    assert _time(done["history"][1]["started_at"]) >= not_before


def _time(text: str):
    from datetime import datetime

    return datetime.fromisoformat(text.replace("Z", "+00:00"))


def test_claim_leaves_a_job_alone_until_its_back_off_ends(queue):
    job_id = queue.enqueue("flaky", {}, max_attempts=3)
    lease = queue.claim("w", lease_s=30)
    assert queue.fail(lease, {"type": "LLMUnavailable", "message": "down"}, retry=True,
                      backoff_s=60)
    job = queue.get(job_id)
    assert job["status"] == "queued" and job["not_before"] is not None
    assert queue.claim("w", lease_s=30) is None
    assert [a["outcome"] for a in job["history"]] == ["retry"]


def test_history_says_which_attempts_ended_with_a_dead_worker_or_a_shutdown(queue):
    import time

    job_id = queue.enqueue("sleep", {}, max_attempts=3)
    first = queue.claim("dead", lease_s=0.01)
    time.sleep(0.05)  # the lease runs out: the next claim takes the job over
    second = queue.claim("alive", lease_s=30)
    assert second.job_id == job_id and second.attempt == 2
    assert not queue.complete(first, {"late": True})  # the dead worker's write is fenced off
    assert queue.release(second)  # shutdown: handed back, the attempt not counted
    third = queue.claim("alive", lease_s=30)
    assert third.attempt == 2 and queue.complete(third, {"ok": True})
    history = queue.get(job_id)["history"]
    assert [(a["attempt"], a["worker_id"], a["outcome"]) for a in history] == [
        (1, "dead", "lease_expired"), (2, "alive", "released"), (2, "alive", "succeeded")]
