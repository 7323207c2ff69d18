"""/v1/jobs: a job's status, progress and result, its images, and cancellation."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response

from app.api.deps import QueueDep, SettingsDep
from app.api.errors import error_responses
from app.jobs import service
from app.jobs.schemas import JobOut

router = APIRouter(prefix="/v1/jobs", tags=["jobs"])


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
