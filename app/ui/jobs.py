"""Console pages of jobs: the queue by state, and one job (tabletop renders and verdict, an
augment run's progress, live while it runs, and its accepted and rejected candidates, a solve
job's tries)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Query, Request, Response
from starlette.concurrency import run_in_threadpool

from app.api import jobs as jobs_api
from app.api.deps import QueueDep
from app.jobs import service
from app.jobs.queue import STATUSES, TERMINAL_STATUSES
from app.jobs.schemas import JobStatus
from app.solve import SolveOut
from app.ui.access import ui_read
from app.ui.rendering import UIRoute, is_htmx, render

router = APIRouter(prefix="/ui/jobs", route_class=UIRoute, include_in_schema=False,
                   dependencies=[Depends(ui_read)])


@router.get("")
def jobs_page(request: Request, queue: QueueDep, status: JobStatus | None = None,
              kind: Annotated[str | None, Query(max_length=40)] = None):
    jobs = service.list_jobs(queue, status=status, kind=kind or None, limit=100)
    active = any(j.status not in TERMINAL_STATUSES for j in jobs.items)
    template = "_jobs.html" if is_htmx(request) else "jobs.html"
    return render(request, template, jobs=jobs, statuses=STATUSES, status=status,
                  kind=kind or "", active=active)


@router.get("/{job_id}")
async def job_page(request: Request, job_id: str, queue: QueueDep):
    job = await run_in_threadpool(service.get_job, queue, job_id)
    solved = None
    if job.kind == "solve" and job.result is not None:
        solved = SolveOut.model_validate(job.result)
    template = "_job.html" if is_htmx(request) else "job.html"
    return render(request, template, job=job, solved=solved,
                  live=job.status not in TERMINAL_STATUSES)


@router.get("/{job_id}/images/{name}")
def job_image(job_id: str, name: str, queue: QueueDep) -> Response:
    """The API's GET /v1/jobs/{id}/images/{name}, reachable with the console's cookie."""
    return jobs_api.get_job_image(job_id, name, queue)
