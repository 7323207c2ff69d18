"""POST /v1/solve: one call from a question to a checked answer (app.solve)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query
from fastapi.encoders import jsonable_encoder
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from app.api.bodies import BoundedJSONRoute
from app.api.deps import ServicesDep
from app.api.errors import ErrorOut, error_responses
from app.api.params import WaitS
from app.jobs.schemas import JobOut
from app.jobs.states import JobState
from app.solve import SolveIn, SolveOut, check_request, solve
from app.solve.jobs import job_error_status, submit_solve
from app.solve.solver import TABLETOP_DOMAIN

router = APIRouter(prefix="/v1", tags=["solve"], route_class=BoundedJSONRoute)

_ERROR_BODY = {"model": ErrorOut}


@router.post("/solve", response_model=SolveOut, summary="Solve a question: select, prompt, generate, run, retry",
             responses={202: {"model": JobOut, "description": "tabletop: the `solve` job, queued or running; "
                              "poll GET /v1/jobs/{id} (its result is this endpoint's 200 body)"},
                        **error_responses(404, 409, s409="tabletop with wait=true: the solve job was "
                                          "cancelled (`job_id` names it)"),
                        502: {**_ERROR_BODY, "description": "the LLM failed (bad answer, refused "
                              "request) or the solve job failed (`job_id` names it)"},
                        503: {**_ERROR_BODY, "description": "the LLM or the sandbox is not available"},
                        504: {**_ERROR_BODY, "description": "the LLM did not answer in time"}})
async def solve_question(
    body: SolveIn,
    services: ServicesDep,
    wait_s: WaitS,
    wait: Annotated[bool, Query(description="tabletop: wait for the solve job (up to wait_s) and answer "
                                "200 with the finished solve")] = False,
) -> SolveOut:
    """Selects the pool's examples for the question (`strategy`, `select` knobs), renders the
    pool's prompt, asks the LLM for a program and runs it: math in the sandbox, now; robot code
    in the simulator, as a `solve` job that a worker runs (202 + job, or `?wait=true`). With
    `retries`, a program that crashes, times out, sets no `ans` or fails its task's check goes
    back to the LLM with its error; every try is in `tries`, every step's cost in `steps`."""
    domain, _problem = await run_in_threadpool(check_request, services, body)
    if domain != TABLETOP_DOMAIN:
        return (await run_in_threadpool(solve, services, body)).out
    job = await submit_solve(services.queue, body, services.settings, wait=wait, wait_s=wait_s)
    headers = {"Location": f"/v1/jobs/{job.id}"}
    if job.status == JobState.SUCCEEDED and job.result is not None:
        return JSONResponse(jsonable_encoder(SolveOut.model_validate(job.result)), headers=headers)
    if job.status in (JobState.FAILED, JobState.CANCELLED):
        error = job.error or {}
        detail = (f"the solve job {job.id} {job.status}: {error.get('type', 'error')}: "
                  f"{error.get('message', '')}".rstrip(": "))
        return JSONResponse({"detail": detail, "field": None, "job_id": job.id},
                            status_code=job_error_status(job.error) if job.status == JobState.FAILED else 409,
                            headers=headers)
    return JSONResponse(jsonable_encoder(job), status_code=202, headers=headers)
