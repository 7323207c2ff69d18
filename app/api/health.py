"""Liveness and readiness."""

from __future__ import annotations

from typing import Any, Literal

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from sqlalchemy import text

router = APIRouter(tags=["health"])


class ReadyOut(BaseModel):
    status: Literal["ready", "not ready"]
    checks: dict[str, dict[str, Any]] = Field(
        description="Each component: {ok: bool, ...} (database, embedder, llm, sandbox)")


class AliveOut(BaseModel):
    status: Literal["ok"]


@router.get("/healthz", response_model=AliveOut)
def healthz() -> dict[str, str]:
    """The process is alive (no dependency checked)."""
    return {"status": "ok"}


@router.get("/readyz", response_model=ReadyOut,
            responses={503: {"model": ReadyOut, "description": "a dependency is not ready"}})
def readyz(request: Request) -> JSONResponse:
    """Ready when the database answers and the embedder is loaded; lists each component."""
    state = request.app.state
    checks: dict[str, dict] = {}
    try:
        with state.engine.connect() as conn:
            conn.execute(text("SELECT 1"))
        checks["database"] = {"ok": True, "backend": state.engine.dialect.name}
    except Exception as exc:  # noqa: BLE001 - report, do not crash
        checks["database"] = {"ok": False, "error": str(exc)[:200]}
    embedder = getattr(state, "embedder", None)
    checks["embedder"] = ({"ok": True, "model": embedder.name, "dim": embedder.dim}
                          if embedder else {"ok": False, "error": "loading"})
    for name, probe in getattr(state, "readiness_probes", {}).items():
        try:
            checks[name] = probe()
        except Exception as exc:  # noqa: BLE001
            checks[name] = {"ok": False, "error": str(exc)[:200]}
    ready = all(c.get("ok") for c in checks.values())
    return JSONResponse({"status": "ready" if ready else "not ready", "checks": checks},
                        status_code=200 if ready else 503)
