"""Console pages of jobs: the queue by state, each job with what it is about (question or
instruction, pool, strategy) and what came of it (app/ui/job_views.py); one job (tabletop renders,
program and verdict, an augment run's progress, live while it runs, and its accepted and rejected
candidates, a solve job's tries), where it waits when queued, and a cancel button."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Query, Request, Response
from starlette.concurrency import run_in_threadpool

from app.api.deps import QueueDep, SessionDep
from app.errors import NotFound
from app.jobs import operations
from app.jobs.schemas import JobStatus
from app.jobs.states import TERMINAL_STATES, JobState
from app.solve import SolveOut
from app.ui import job_views
from app.ui.access import ui_read, ui_write
from app.ui.rendering import UIRoute, is_htmx, redirect, render

router = APIRouter(prefix="/ui/jobs", route_class=UIRoute, include_in_schema=False,
                   dependencies=[Depends(ui_read)])
LIST_LIMIT = 100


@router.get("")
def jobs_page(request: Request, queue: QueueDep, session: SessionDep,
              status: JobStatus | None = None,
              kind: Annotated[str | None, Query(max_length=40)] = None):
    rows = job_views.job_rows(session, status=status, kind=kind or None, limit=LIST_LIMIT)
    active = any(j.status not in TERMINAL_STATES for j in rows)
    template = "_jobs.html" if is_htmx(request) else "jobs.html"
    return render(request, template, rows=rows, counts=queue.counts(), statuses=list(JobState),
                  labels=job_views.STATE_LABELS, status=status, kind=kind or "", active=active)


@router.get("/{job_id}")
async def job_page(request: Request, job_id: str, queue: QueueDep, session: SessionDep):
    raw = await run_in_threadpool(queue.get, job_id)
    if raw is None:
        raise NotFound(f"no job {job_id!r}", field="job_id")
    job = await run_in_threadpool(operations.get_job, queue, job_id)
    solved = None
    if job.kind == "solve" and job.result is not None:
        solved = SolveOut.model_validate(job.result)
    place = None
    if job.status == JobState.QUEUED:
        place = await run_in_threadpool(job_views.queue_place, session, job_id)
    template = "_job.html" if is_htmx(request) else "job.html"
    return render(request, template, job=job, solved=solved,
                  live=job.status not in TERMINAL_STATES, place=place,
                  state=job_views.STATE_LABELS.get(job.status, job.status),
                  context=job_views.context_of(job.kind, raw.get("payload"), job.result),
                  outcome=job_views.outcome_of(job.kind, job.status, job.result, job.error),
                  progress_text=job_views.progress_words(job.kind, job.progress))


@router.post("/{job_id}/cancel", dependencies=[Depends(ui_write)])
async def cancel_job(request: Request, job_id: str, queue: QueueDep):
    """The API's POST /v1/jobs/{id}/cancel: a queued job stops now, a running one soon."""
    await run_in_threadpool(operations.cancel_job, queue, job_id)
    return redirect(request, f"/ui/jobs/{job_id}")


@router.get("/{job_id}/images/{name}")
def job_image(job_id: str, name: str, queue: QueueDep) -> Response:
    """The API's GET /v1/jobs/{id}/images/{name}, reachable with the console's cookie."""
    data, content_type = operations.get_job_image(queue, job_id, name)
    return Response(content=data, media_type=content_type, headers=operations.IMAGE_HEADERS)
