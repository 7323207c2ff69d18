"""Job kind `tabletop`: run one robot program in the simulator, inside the sandbox; and its
submission (what POST /v1/execute with kind "tabletop" calls).

Payload: `TabletopExecuteIn` (``{"code", "scene" | "task", "timeout_s", "max_actions"}``, the
limits filled from the settings when the job is queued). The episode runs in the worker's
tabletop pool (`Services.tabletop_sandbox`); a child program's LLM call comes back over the pipe
and is answered through the worker's LLM (`app.tabletop.execution.host_calls`).

Result: what `app.tabletop.runner.run_episode` returns (success against the task's check when a
task was given, error with type, message and line, the robot actions, final object poses, child
calls), minus the PNG renders, which are stored with the job (`GET /v1/jobs/{id}/images/{name}`).
When the sandbox itself stops the episode (wall clock, memory, a crash of the simulator) the
result has ``success: false`` and that error.

Progress: ``{stage, child_calls, actions_started}``, updated at every child call and robot
action. Cancellation is checked before the episode, at every child call and robot action (the
host answers the sandbox with an error, which ends the program) and after the episode; a
program that computes for long without acting runs on until its timeout.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from starlette.concurrency import run_in_threadpool

from app.errors import InvalidInput
from app.jobs.operations import get_job, wait_for_job
from app.jobs.queue import JobQueue
from app.jobs.registry import JobContext, JobOutput, RetryableJobError
from app.jobs.schemas import JobOut
from app.jobs.states import TERMINAL_STATES
from app.tabletop.execution import host_calls, run_program
from app.tabletop.schemas import TabletopExecuteIn

if TYPE_CHECKING:
    from app.config import Settings

TABLETOP_KIND = "tabletop"


def run_tabletop_job(ctx: JobContext) -> JobOutput:
    spec = TabletopExecuteIn.model_validate(ctx.payload)
    settings = ctx.services.settings
    ctx.raise_if_cancelled()
    counts = {"child_calls": 0, "actions_started": 0}

    def on_child_call() -> None:
        counts["child_calls"] += 1
        ctx.report_progress({"stage": "running", **counts})

    def on_action(done: int | None) -> None:
        counts["actions_started"] = done + 1 if done is not None else counts["actions_started"] + 1
        ctx.report_progress({"stage": "running", **counts})

    ctx.report_progress({"stage": "running", **counts})
    handler = host_calls(ctx.services.llm.get, tag=f"job:{ctx.job_id}",
                         on_child_call=on_child_call, on_action=on_action,
                         cancelled=lambda: ctx.cancelled)
    from app.sandbox import SandboxUnavailable

    try:
        episode = run_program(
            ctx.services.tabletop_sandbox, spec.code, scene=spec.scene, task=spec.task,
            timeout_s=spec.timeout_s or settings.tabletop.timeout_s,
            max_actions=spec.max_actions or settings.tabletop.max_actions,
            host_handler=handler, report_actions=True)
    except SandboxUnavailable as exc:
        raise RetryableJobError(f"the tabletop sandbox could not start: {exc}") from exc
    ctx.raise_if_cancelled()
    ctx.report_progress({"stage": "done", **counts})
    return JobOutput(result=episode.result, images=episode.images)


# --- submission ---------------------------------------------------------------------------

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


def enqueue_tabletop(queue: JobQueue, spec: TabletopExecuteIn, settings: Settings) -> str:
    """Check the scene or task and enqueue the robot program as a `tabletop` job; its id."""
    check_scene_or_task(spec)
    payload = spec.model_copy(update={
        "timeout_s": spec.timeout_s or settings.tabletop.timeout_s,
        "max_actions": spec.max_actions or settings.tabletop.max_actions,
    }).model_dump(mode="json")
    return queue.enqueue(TABLETOP_KIND, payload, max_attempts=settings.jobs.max_attempts)


async def submit_tabletop(
    queue: JobQueue,
    spec: TabletopExecuteIn,
    settings: Settings,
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
    limit = settings.jobs.wait_timeout_s if wait_s is None else min(wait_s, settings.jobs.wait_timeout_s)
    job = await wait_for_job(queue, job_id, limit)
    return (200 if job.status in TERMINAL_STATES else 202), job
