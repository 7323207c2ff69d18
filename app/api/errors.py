"""Every error leaves as JSON ``{"detail": "<what is wrong and what to do>", ...}`` with a 4xx
status; nothing a client sends can produce a 500."""

from __future__ import annotations

import json
import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from sqlalchemy.exc import OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.errors import ExemplarError

log = logging.getLogger("exemplar.api")


def _loc(parts: tuple | list) -> str:
    shown = [str(p) for p in parts if p not in ("body",)] or ["body"]
    return ".".join(shown)


def _describe(err: dict) -> str:
    loc = _loc(err.get("loc", ()))
    kind = err.get("type", "")
    msg = err.get("msg", "invalid")
    if kind == "extra_forbidden":
        return f"{loc}: unknown field; remove it (see the schema in /openapi.json)"
    if kind == "missing":
        return f"{loc}: field required"
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    return f"{loc}: {msg}"


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(ExemplarError)
    async def _domain_error(_request: Request, exc: ExemplarError) -> JSONResponse:
        body = {"detail": exc.message}
        if exc.field:
            body["field"] = exc.field
        return JSONResponse(body, status_code=exc.status_code)

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = list(exc.errors())
        for err in errors:
            if err.get("type") == "json_invalid":
                ctx = err.get("ctx") or {}
                where = err.get("loc", ("body", "?"))
                return JSONResponse(
                    {"detail": f"request body is not valid JSON (at position {where[-1]}): "
                               f"{ctx.get('error', 'syntax error')}; send a JSON object"},
                    status_code=400)
        problems = [_describe(e) for e in errors]
        return JSONResponse(
            {"detail": "; ".join(problems[:5]) + (" …" if len(problems) > 5 else ""),
             "errors": [{"field": _loc(e.get("loc", ())), "message": _describe(e),
                         "type": e.get("type")} for e in errors[:50]]},
            status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(_request: Request, exc: StarletteHTTPException) -> JSONResponse:
        detail = exc.detail if isinstance(exc.detail, str) else json.dumps(exc.detail)
        return JSONResponse({"detail": detail}, status_code=exc.status_code,
                            headers=getattr(exc, "headers", None))

    @app.exception_handler(OperationalError)
    async def _database_unavailable(_request: Request, exc: OperationalError) -> JSONResponse:
        # The database is down, restarting, unreachable or locked: the request may succeed
        # later, and the engine's pool replaces the broken connections by itself.
        from app.store.db import is_missing_schema

        log.warning("database unavailable: %s", str(exc.orig)[:300])
        detail = ("the database has no exemplar tables (or an old schema): run `exemplar migrate`"
                  if is_missing_schema(exc) else
                  "the database is unavailable (down, restarting or busy); retry in a few seconds")
        return JSONResponse({"detail": detail, "field": None}, status_code=503,
                            headers={"Retry-After": "5"})

    @app.exception_handler(Exception)
    async def _unexpected(_request: Request, exc: Exception) -> JSONResponse:
        log.exception("unhandled error", exc_info=exc)
        return JSONResponse({"detail": "internal error; the server log has the details"},
                            status_code=500)
