"""/v1/jobs: the queue's recent jobs; a job's status, progress and result, its images,
cancellation and retry."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query, Response

from app.api.bodies import BoundedJSONRoute
from app.api.deps import QueueDep
from app.api.errors import error_responses
from app.api.params import PollWaitS
from app.job_kinds import JOB_KINDS
from app.jobs import operations
from app.jobs.schemas import JobList, JobOut, JobStatus

router = APIRouter(prefix="/v1/jobs", tags=["jobs"], route_class=BoundedJSONRoute)

JobKind = Literal["tabletop", "augment", "solve", "reembed"]
assert set(JobKind.__args__) == set(JOB_KINDS)  # type: ignore[attr-defined]


@router.get("", response_model=JobList, summary="The newest jobs, and how many are in each state")
def list_jobs(
    queue: QueueDep,
    status: JobStatus | None = None,
    kind: JobKind | None = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
) -> JobList:
    return operations.list_jobs(queue, status=status, kind=kind, limit=limit)


@router.get("/{job_id}", response_model=JobOut, responses=error_responses(404))
async def get_job(
    job_id: str,
    queue: QueueDep,
    wait_s: PollWaitS,
) -> JobOut:
    return await operations.wait_for_job(queue, job_id, wait_s)


@router.get(
    "/{job_id}/images/{name}",
    response_class=Response,
    responses={200: {"content": {"image/png": {"schema": {"type": "string", "format": "binary"}}},
                     "description": "The PNG"}, **error_responses(404)},
)
def get_job_image(job_id: str, name: str, queue: QueueDep) -> Response:
    data, content_type = operations.get_job_image(queue, job_id, name)
    return Response(content=data, media_type=content_type, headers=operations.IMAGE_HEADERS)


@router.post("/{job_id}/cancel", response_model=JobOut,
             responses=error_responses(404, 409, s409="the job already finished"))
def cancel_job(job_id: str, queue: QueueDep) -> JobOut:
    return operations.cancel_job(queue, job_id)


@router.post("/{job_id}/retry", response_model=JobOut,
             summary="Run a failed job once more",
             responses=error_responses(404, 409, s409="the job has not failed"))
def retry_job(job_id: str, queue: QueueDep) -> JobOut:
    """Queues a failed job again with one more attempt allowed; it runs as soon as a worker is
    free. Its `history` keeps the attempts before (and their errors)."""
    return operations.retry_job(queue, job_id)
