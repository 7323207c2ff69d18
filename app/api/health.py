"""Liveness and readiness."""

from __future__ import annotations

from typing import Any, Literal

from fastapi import APIRouter
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field

from app.api.deps import ServicesDep
from app.jobs.presence import recent_workers

router = APIRouter(tags=["health"])


class ReadyOut(BaseModel):
    status: Literal["ready", "not ready"]
    checks: dict[str, dict[str, Any]] = Field(
        description="Each component: {ok: bool, ...} (database, embedder, llm with the endpoint "
        "this process calls, sandbox)")
    workers: list[dict[str, Any]] = Field(
        default_factory=list, description="Workers seen lately: id, host, pid, kinds, "
        "concurrency, llm_endpoint, seen_s_ago")


class AliveOut(BaseModel):
    status: Literal["ok"]


@router.get("/healthz", response_model=AliveOut, name="get_health")
def healthz() -> dict[str, str]:
    """The process is alive (no dependency checked)."""
    return {"status": "ok"}


@router.get("/readyz", response_model=ReadyOut, name="get_readiness",
            responses={503: {"model": ReadyOut, "description": "a dependency is not ready"}})
def readyz(services: ServicesDep) -> JSONResponse:
    """Ready when the database answers and the embedder is loaded; lists each component (the
    LLM with the endpoint this process calls) and the workers seen lately with theirs."""
    checks = services.readiness()
    ready = all(c.get("ok") for c in checks.values())
    body = {"status": "ready" if ready else "not ready", "checks": checks,
            "workers": recent_workers(services)}
    return JSONResponse(body, status_code=200 if ready else 503)
