"""POST /v1/execute: run a program in the sandbox and say what it did."""

from __future__ import annotations

from fastapi import APIRouter, Request
from starlette.concurrency import run_in_threadpool

from app.errors import InvalidInput, Unavailable
from app.sandbox import SandboxUnavailable
from app.sandbox.schemas import ExecuteIn, ExecuteOut
from app.sandbox.service import execute_python

router = APIRouter(prefix="/v1", tags=["execute"])


@router.post("/execute", response_model=ExecuteOut, response_model_exclude_unset=True,
             summary="Run a Python program in the sandbox",
             responses={503: {"description": "the sandbox could not be started"}})
async def execute(body: ExecuteIn, request: Request) -> ExecuteOut:
    """Runs `code` in a fresh sandboxed process. A program that fails, times out or is stopped
    is still a 200, with `error` set: the request was fine, the program was not."""
    settings = request.app.state.settings
    if body.timeout_s is not None and body.timeout_s > settings.sandbox_timeout_max_s:
        raise InvalidInput(f"timeout_s: at most {settings.sandbox_timeout_max_s:g} s "
                           "(EXEMPLAR_SANDBOX_TIMEOUT_MAX_S)", field="timeout_s")
    try:
        out = await run_in_threadpool(
            execute_python, request.app.state.sandbox_pool, body.code, timeout_s=body.timeout_s,
            expected=body.expected, rel_tol=body.rel_tol, use_abs=body.use_abs)
    except SandboxUnavailable as exc:
        raise Unavailable(f"the sandbox is not available: {exc}") from None
    return ExecuteOut(**out)
