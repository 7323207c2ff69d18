"""Job kind `solve`: a whole solve (selection, LLM calls, every episode and retry) in a worker,
and its submission. The API queues a tabletop solve as this job (see app.solve.solver for why);
a benchmark may queue any solve, math too, to spread questions over workers.

Payload: `SolveIn` as JSON. Result: `SolveOut` as JSON, its render URLs pointing at this job's
images (`try<n>_before`, `try<n>_after`, ...). Progress: ``{stage, attempt, tries}``.
A failing LLM fails the job (its error type names the `app.llm.errors` class); a sandbox that
cannot start is worth another attempt.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from starlette.concurrency import run_in_threadpool

from app.errors import Unavailable
from app.jobs.operations import get_job, wait_for_job
from app.jobs.queue import JobQueue
from app.jobs.registry import JobContext, JobOutput, RetryableJobError
from app.jobs.schemas import JobOut
from app.solve.schemas import SolveIn
from app.solve.solver import solve

if TYPE_CHECKING:
    from app.config import Settings

SOLVE_KIND = "solve"


def run_solve_job(ctx: JobContext) -> JobOutput:
    spec = SolveIn.model_validate(ctx.payload)
    try:
        solved = solve(ctx.services, spec, tag=f"job:{ctx.job_id}", job_id=ctx.job_id,
                       progress=ctx.report_progress, check_cancelled=ctx.raise_if_cancelled)
    except Unavailable as exc:
        raise RetryableJobError(str(exc)) from exc
    return JobOutput(result=solved.out.model_dump(mode="json"), images=solved.images)


def enqueue_solve(queue: JobQueue, spec: SolveIn, settings: Settings) -> str:
    """Queue a solve as a `solve` job (check the request first: `check_request`); its id."""
    return queue.enqueue(SOLVE_KIND, spec.model_dump(mode="json", exclude_none=True),
                         max_attempts=settings.jobs.max_attempts)


async def submit_solve(queue: JobQueue, spec: SolveIn, settings: Settings, *, wait: bool = False,
                       wait_s: float | None = None) -> JobOut:
    """Queue the solve; with `wait`, wait for it up to the limit. The job as it then is."""
    job_id = await run_in_threadpool(enqueue_solve, queue, spec, settings)
    if not wait:
        return await run_in_threadpool(get_job, queue, job_id)
    limit = settings.jobs.wait_timeout_s if wait_s is None else min(wait_s, settings.jobs.wait_timeout_s)
    return await wait_for_job(queue, job_id, limit)


def job_error_status(error: dict[str, Any] | None) -> int:
    """The HTTP status a failed solve job answers with under `?wait=true`: an LLM failure's own
    (502/503/504, as a math solve would answer), else 502 (the worker could not solve it)."""
    from app.llm import errors as llm_errors

    kind = getattr(llm_errors, str((error or {}).get("type") or ""), None)
    if isinstance(kind, type) and issubclass(kind, llm_errors.LLMError):
        return kind.status_code
    return 502


__all__ = ["SOLVE_KIND", "enqueue_solve", "job_error_status", "run_solve_job",
           "submit_solve"]
