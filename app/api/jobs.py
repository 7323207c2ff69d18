"""/v1/jobs: the queue's recent jobs; a job's status, progress and result, its images, and cancellation."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response

from app.api.bodies import BoundedJSONRoute
from app.api.deps import QueueDep, SettingsDep
from app.api.errors import error_responses
from app.jobs import service
from app.jobs.schemas import JobList, JobOut, JobStatus

router = APIRouter(prefix="/v1/jobs", tags=["jobs"], route_class=BoundedJSONRoute)


@router.get("", response_model=JobList, summary="The newest jobs, and how many are in each state")
def list_jobs(
    queue: QueueDep,
    status: JobStatus | None = None,
    kind: Annotated[str | None, Query(max_length=40, description="e.g. tabletop, augment, solve")] = None,
    limit: Annotated[int, Query(ge=1, le=500)] = 50,
) -> JobList:
    return service.list_jobs(queue, status=status, kind=kind, limit=limit)


@router.get("/{job_id}", response_model=JobOut, responses=error_responses(404))
async def get_job(
    job_id: str,
    queue: QueueDep,
    settings: SettingsDep,
    wait_s: Annotated[
        float, Query(ge=0, description="Wait up to this long for the job to finish "
                     "(capped by EXEMPLAR_JOB_WAIT_TIMEOUT_S)")
    ] = 0.0,
) -> JobOut:
    return await service.wait_for_job(queue, job_id, min(wait_s, settings.job_wait_timeout_s))


@router.get(
    "/{job_id}/images/{name}",
    response_class=Response,
    responses={200: {"content": {"image/png": {"schema": {"type": "string", "format": "binary"}}},
                     "description": "The PNG"}, **error_responses(404)},
)
def get_job_image(job_id: str, name: str, queue: QueueDep) -> Response:
    data, content_type = service.get_job_image(queue, job_id, name)
    return Response(content=data, media_type=content_type,
                    headers={"Cache-Control": "public, max-age=31536000, immutable"})


@router.post("/{job_id}/cancel", response_model=JobOut,
             responses=error_responses(404, 409, s409="the job already finished"))
def cancel_job(job_id: str, queue: QueueDep) -> JobOut:
    return service.cancel_job(queue, job_id)
