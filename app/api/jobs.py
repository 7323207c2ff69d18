"""/v1/jobs: a job's status, progress and result, its images, and cancellation."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Query, Request, Response
from fastapi.encoders import jsonable_encoder
from fastapi.responses import JSONResponse

from app.api.deps import SettingsDep
from app.api.errors import error_responses
from app.jobs import service
from app.jobs.queue import JobQueue
from app.jobs.schemas import JobOut, TabletopExecuteIn

router = APIRouter(prefix="/v1/jobs", tags=["jobs"])


def get_job_queue(request: Request) -> JobQueue:
    queue = getattr(request.app.state, "job_queue", None)
    if queue is None:
        engine = getattr(request.app.state, "engine", None)
        if engine is None:
            engine = request.app.state.sessionmaker.kw["bind"]
        queue = request.app.state.job_queue = JobQueue(engine)
    return queue


QueueDep = Annotated[JobQueue, Depends(get_job_queue)]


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


async def execute_tabletop(request: Request, body: TabletopExecuteIn, *, wait: bool = False,
                           wait_s: float | None = None) -> JSONResponse:
    """The tabletop branch of POST /v1/execute: enqueue a `tabletop` job; 202 with the job, or
    200 with the finished job when `wait` and it finished within the wait."""
    status_code, job = await service.submit_tabletop(
        get_job_queue(request), body, request.app.state.settings, wait=wait, wait_s=wait_s)
    return JSONResponse(jsonable_encoder(job), status_code=status_code,
                        headers={"Location": f"/v1/jobs/{job.id}"})
