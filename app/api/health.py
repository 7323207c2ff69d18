"""Liveness and readiness."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse

from app.api.deps import ServicesDep
from app.jobs.workers import recent_workers

router = APIRouter(tags=["health"])


@router.get("/healthz")
def healthz() -> dict[str, str]:
    """The process is alive (no dependency checked)."""
    return {"status": "ok"}


@router.get("/readyz", responses={503: {"description": "a dependency is not ready"}})
def readyz(services: ServicesDep) -> JSONResponse:
    """Ready when the database answers and the embedder is loaded; lists each component (the
    LLM with the endpoint this process calls) and the workers seen lately with theirs."""
    checks = services.readiness()
    ready = all(c.get("ok") for c in checks.values())
    body = {"status": "ready" if ready else "not ready", "checks": checks,
            "workers": recent_workers(services)}
    return JSONResponse(body, status_code=200 if ready else 503)
