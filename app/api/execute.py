"""POST /v1/execute: run a program in the sandbox and say what it did."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query
from fastapi.encoders import jsonable_encoder
from fastapi.responses import JSONResponse
from pydantic import Discriminator, Tag
from starlette.concurrency import run_in_threadpool

from app import telemetry
from app.api.bodies import BoundedJSONRoute
from app.api.deps import ServicesDep
from app.api.errors import error_responses
from app.api.params import WaitS
from app.errors import InvalidInput, Unavailable
from app.jobs.schemas import JobOut
from app.sandbox import SandboxUnavailable
from app.sandbox.execution import execute_python
from app.sandbox.schemas import ExecuteIn, ExecuteOut
from app.tabletop.jobs import submit_tabletop
from app.tabletop.schemas import TabletopExecuteIn

router = APIRouter(prefix="/v1", tags=["execute"], route_class=BoundedJSONRoute)


def _kind(body) -> str:
    return body.get("kind", "python") if isinstance(body, dict) else getattr(body, "kind", "python")


# "python" (the default) runs now in the sandbox; "tabletop" becomes a job (app.jobs).
ExecuteBody = Annotated[
    Annotated[ExecuteIn, Tag("python")] | Annotated[TabletopExecuteIn, Tag("tabletop")],
    Discriminator(_kind, custom_error_type="invalid_kind",
                  custom_error_message='kind must be "python" or "tabletop"'),
]


@router.post("/execute", response_model=ExecuteOut, response_model_exclude_unset=True,
             name="execute_program",
             summary="Run a Python program in the sandbox",
             responses={**error_responses(503, s503="the sandbox could not be started"),
                        201: {"model": JobOut, "description": 'kind "tabletop" with wait=true: '
                              "the job, finished within the wait (succeeded, failed or "
                              "cancelled)"},
                        202: {"model": JobOut, "description": 'kind "tabletop": the job, queued '
                              "or running; poll GET /v1/jobs/{id}"}})
async def execute(
    body: ExecuteBody,
    services: ServicesDep,
    wait_s: WaitS,
    wait: Annotated[bool, Query(description='kind "tabletop": wait for the job to finish '
                                "(up to wait_s) and answer 201 with it")] = False,
) -> ExecuteOut:
    """Runs `code` in a fresh sandboxed process. A program that fails, times out or is stopped
    is still a 200, with `error` set: the request was fine, the program was not.

    With `"kind": "tabletop"` the robot program runs in the simulator as a job: 202 with the
    job (its result, renders and status at /v1/jobs/{id}), or with `?wait=true` 201 with the
    finished job when it finishes within the wait. 200 is always the python `ExecuteOut`."""
    settings = services.settings
    if isinstance(body, TabletopExecuteIn):
        status_code, job = await submit_tabletop(services.queue, body, settings, wait=wait,
                                                 wait_s=wait_s)
        finished = status_code == 200  # (submit_tabletop's 200): 201 here, one body per status
        return JSONResponse(jsonable_encoder(job), status_code=201 if finished else 202,
                            headers={"Location": f"/v1/jobs/{job.id}"})
    if body.timeout_s is not None and body.timeout_s > settings.sandbox.timeout_max_s:
        raise InvalidInput(f"timeout_s: at most {settings.sandbox.timeout_max_s:g} s "
                           "(EXEMPLAR_SANDBOX_TIMEOUT_MAX_S)", field="timeout_s")
    try:
        with telemetry.span("sandbox.run", {"exemplar.sandbox.profile": "math",
                                            "exemplar.sandbox.timeout_s": body.timeout_s}) as span:
            out = await run_in_threadpool(
                execute_python, services.math_sandbox, body.code, timeout_s=body.timeout_s,
                expected=body.expected, rel_tol=body.rel_tol, use_abs=body.use_abs)
            telemetry.set_attributes(span, {"exemplar.sandbox.error": (out.get("error") or {}).get("type")})
    except SandboxUnavailable as exc:
        raise Unavailable(f"the sandbox is not available: {exc}") from None
    return ExecuteOut(**out)
