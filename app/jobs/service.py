"""Job operations the API calls: look up, wait for, cancel, and submit tabletop executions."""

from __future__ import annotations

import asyncio
import time
from typing import Any

from starlette.concurrency import run_in_threadpool

from app.errors import Conflict, InvalidInput, NotFound
from app.jobs.queue import TERMINAL_STATUSES, JobQueue
from app.jobs.schemas import JobOut, TabletopExecuteIn, job_out

TABLETOP_KIND = "tabletop"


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
        if job.status in TERMINAL_STATUSES or left <= 0:
            return job
        await asyncio.sleep(min(poll_s, left))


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
    if before["status"] in TERMINAL_STATUSES and before["status"] != "cancelled":
        raise Conflict(f"job {job_id} already {before['status']}; there is nothing to cancel")
    return job_out(queue.request_cancel(job_id))


def check_scene_or_task(spec: TabletopExecuteIn) -> None:
    """Refuse a scene or task the simulator cannot build, before it becomes a job (422)."""
    from app.tabletop.scene import normalize_scene
    from app.tabletop.tasks import task_from_spec

    field = "task" if spec.task is not None else "scene"
    if spec.task is None and spec.scene is None:
        raise InvalidInput('give a scene {"objects": ["red block", "blue bowl"]} or a task '
                           '{"template": "UI1", "seed": 0}', field="scene")
    try:
        if spec.task is not None:
            task_from_spec(spec.task)
        else:
            normalize_scene(spec.scene)
    except (ValueError, KeyError, TypeError) as exc:
        raise InvalidInput(f"{field}: {exc}", field=field) from None


def tabletop_payload(spec: TabletopExecuteIn, settings: Any) -> dict[str, Any]:
    return {
        "code": spec.code,
        "scene": spec.scene,
        "task": spec.task,
        "timeout_s": spec.timeout_s or settings.tabletop_timeout_s,
        "max_actions": spec.max_actions or settings.tabletop_max_actions,
    }


def enqueue_tabletop(queue: JobQueue, spec: TabletopExecuteIn, settings: Any) -> str:
    """Check the scene or task and enqueue the robot program as a `tabletop` job; its id."""
    check_scene_or_task(spec)
    return queue.enqueue(
        TABLETOP_KIND, tabletop_payload(spec, settings), max_attempts=settings.job_max_attempts
    )


async def submit_tabletop(
    queue: JobQueue,
    spec: TabletopExecuteIn,
    settings: Any,
    *,
    wait: bool = False,
    wait_s: float | None = None,
) -> tuple[int, JobOut]:
    """Enqueue a robot program as a `tabletop` job; with `wait`, wait for it up to the limit.

    Returns (HTTP status, job): 200 when the job finished within the wait, 202 otherwise.
    """
    job_id = await run_in_threadpool(enqueue_tabletop, queue, spec, settings)
    if not wait:
        return 202, await run_in_threadpool(get_job, queue, job_id)
    limit = settings.job_wait_timeout_s if wait_s is None else min(wait_s, settings.job_wait_timeout_s)
    job = await wait_for_job(queue, job_id, limit)
    return (200 if job.status in TERMINAL_STATUSES else 202), job
