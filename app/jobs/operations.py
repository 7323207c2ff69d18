"""Job operations the API calls: look up, wait for, cancel, retry (for every kind of job)."""

from __future__ import annotations

import asyncio
import time

from starlette.concurrency import run_in_threadpool

from app.errors import Conflict, NotFound
from app.jobs.queue import JobQueue
from app.jobs.schemas import JobList, JobOut, JobSummary, job_out
from app.jobs.states import TERMINAL_STATES, JobState


def get_job(queue: JobQueue, job_id: str, *, wait_s: float = 0.0) -> JobOut:
    job = queue.wait(job_id, wait_s) if wait_s > 0 else queue.get(job_id)
    if job is None:
        raise NotFound(f"no job {job_id!r}; use the id that POST /v1/execute or /v1/augment returned",
                       field="job_id")
    return job_out(job)


async def wait_for_job(queue: JobQueue, job_id: str, wait_s: float, *,
                       poll_s: float = 0.1) -> JobOut:
    """`get_job` that waits up to `wait_s` for the job to finish, off the server's threads
    (each poll is one short query; the waiting itself holds no thread)."""
    deadline = time.monotonic() + max(0.0, wait_s)
    while True:
        job = await run_in_threadpool(get_job, queue, job_id)
        left = deadline - time.monotonic()
        if job.status in TERMINAL_STATES or left <= 0:
            return job
        await asyncio.sleep(min(poll_s, left))


def list_jobs(queue: JobQueue, *, status: str | None = None, kind: str | None = None,
              limit: int = 50) -> JobList:
    """The newest `limit` jobs (of one status and kind, when given) and the queue's counts."""
    rows = queue.list_recent(status=status, kind=kind, limit=limit)
    return JobList(items=[JobSummary(**{**row, "progress": row["progress"] or {},
                                        "cancel_requested": bool(row["cancel_requested"])})
                          for row in rows], counts=queue.counts())


#: how an image is served: a job writes each of its images once, so a copy never goes stale
IMAGE_HEADERS = {"Cache-Control": "public, max-age=31536000, immutable"}


def get_job_image(queue: JobQueue, job_id: str, name: str) -> tuple[bytes, str]:
    image = queue.get_image(job_id, name)
    if image is None:
        job = queue.get(job_id)
        if job is None:
            raise NotFound(f"no job {job_id!r}", field="job_id")
        names = ", ".join(job["images"]) or "none yet"
        raise NotFound(f"job {job_id} has no image {name!r} (it has: {names})", field="name")
    return image


def cancel_job(queue: JobQueue, job_id: str) -> JobOut:
    """Cancel a queued job now, ask a running one to stop; a finished job is a 409."""
    before = queue.get(job_id)
    if before is None:
        raise NotFound(f"no job {job_id!r}", field="job_id")
    if before["status"] in TERMINAL_STATES and before["status"] != JobState.CANCELLED:
        raise Conflict(f"job {job_id} already {before['status']}; there is nothing to cancel")
    return job_out(queue.request_cancel(job_id))


def retry_job(queue: JobQueue, job_id: str) -> JobOut:
    """Queue a failed job for one more attempt (its history kept); any other state is a 409."""
    before = queue.get(job_id)
    if before is None:
        raise NotFound(f"no job {job_id!r}", field="job_id")
    if before["status"] != JobState.FAILED:
        raise Conflict(f"job {job_id} is {before['status']}; only a failed job can be retried")
    after = queue.retry(job_id)
    if after is None or after["status"] == JobState.FAILED:  # purged or changed in between
        raise Conflict(f"job {job_id} could not be queued again; GET it to see its state")
    return job_out(after)
