"""Every error leaves as JSON ``{"detail": "<what is wrong and what to do>", "field": ...}`` (the
``ErrorOut`` schema, documented for every 4xx in openapi.yaml); nothing a client sends can
produce a 500."""

from __future__ import annotations

import json
import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from sqlalchemy.exc import DataError, OperationalError
from starlette.exceptions import HTTPException as StarletteHTTPException

from app.errors import ExemplarError

log = logging.getLogger("exemplar.api")


class FieldErrorOut(BaseModel):
    field: str = Field(description="Dotted path of the offending value, e.g. examples.0.question")
    message: str
    type: str | None = Field(description="pydantic's error type, e.g. missing, int_type")


class ErrorOut(BaseModel):
    """The body of every 4xx (and 5xx) answer."""

    detail: str = Field(description="What is wrong and what to do about it")
    field: str | None = Field(description="The request field at fault (dotted path), or null")
    errors: list[FieldErrorOut] | None = Field(
        default=None, description="422 from request validation: every problem (first 50)")


# The description of each status in openapi.yaml; a route lists the ones it can return.
ERROR_DESCRIPTIONS: dict[int, str] = {
    400: "The body is not valid JSON",
    404: "Not found",
    409: "Conflicts with the current state",
    413: "The body is too large: more bytes than EXEMPLAR_MAX_BODY_BYTES (an import file: "
         "EXEMPLAR_MAX_IMPORT_BYTES), JSON nested deeper than EXEMPLAR_MAX_JSON_DEPTH or holding "
         "more values than EXEMPLAR_MAX_JSON_VALUES, or an import of more records than "
         "EXEMPLAR_MAX_IMPORT_RECORDS",
    422: "A field is invalid (`field` names it)",
    503: "A dependency is not available yet; retry",
}


def error_responses(*codes: int, **descriptions: str) -> dict[int | str, dict]:
    """``responses=`` for a route: each status with the ErrorOut body, e.g.
    ``error_responses(404, 409, s404="no such pool")``."""
    return {code: {"model": ErrorOut,
                   "description": descriptions.get(f"s{code}", ERROR_DESCRIPTIONS[code])}
            for code in codes}


def error_body(detail: str, field: str | None = None) -> dict:
    return {"detail": detail, "field": field}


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


def _field(err: dict, body: object) -> str | None:
    """The dotted path of the value at fault in the request. pydantic's `loc` also names the
    branch of a tagged union (e.g. "python" in ("body", "python", "use_abs")); a part that is
    neither a key nor an index of the body sent, and not the last (a missing field), is such a
    branch and is left out."""
    loc = list(err.get("loc", ()))
    source = loc.pop(0) if loc and loc[0] in ("body", "query", "path", "header", "cookie") else None
    if source != "body":
        return ".".join(str(p) for p in loc) or None
    shown, node = [], body
    for i, part in enumerate(loc):
        if isinstance(node, dict) and part in node:
            node = node[part]
        elif isinstance(node, list) and isinstance(part, int) and 0 <= part < len(node):
            node = node[part]
        elif i < len(loc) - 1:
            continue
        shown.append(str(part))
    return ".".join(shown) or None


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(ExemplarError)
    async def _domain_error(_request: Request, exc: ExemplarError) -> JSONResponse:
        return JSONResponse(error_body(exc.message, exc.field), status_code=exc.status_code)

    @app.exception_handler(RequestValidationError)
    async def _validation_error(_request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = list(exc.errors())
        for err in errors:
            if err.get("type") == "json_invalid":
                ctx = err.get("ctx") or {}
                where = err.get("loc", ("body", "?"))
                return JSONResponse(
                    error_body(f"request body is not valid JSON (at position {where[-1]}): "
                               f"{ctx.get('error', 'syntax error')}; send a JSON object"),
                    status_code=400)
        shown = errors[:50]  # a body with thousands of errors is described by its first ones
        problems = [_describe(e) for e in shown]
        body = error_body("; ".join(problems[:5]) + (" …" if len(errors) > 5 else ""),
                          _field(errors[0], exc.body) if errors else None)
        body["errors"] = [{"field": _loc(e.get("loc", ())), "message": problem,
                           "type": e.get("type")} for e, problem in zip(shown, problems)]
        return JSONResponse(body, status_code=422)

    @app.exception_handler(DataError)
    async def _data_error(_request: Request, exc: DataError) -> JSONResponse:
        # The database refused a value the schemas let through (out of its range, a NUL in
        # text on PostgreSQL): the client's value, so a 422, never a 500.
        log.info("database refused a value: %s", str(exc.orig or exc)[:200])
        reason = str(exc.orig or exc).splitlines()[0][:200]
        return JSONResponse(error_body(f"the database cannot store a value of this request "
                                       f"({reason}); send smaller numbers or plain text"),
                            status_code=422)

    @app.exception_handler(OverflowError)
    async def _overflow(_request: Request, exc: OverflowError) -> JSONResponse:
        return JSONResponse(error_body(f"a number in the request is out of range ({exc}); the "
                                       "largest integer is 2**63-1"), status_code=422)

    @app.exception_handler(StarletteHTTPException)
    async def _http_error(_request: Request, exc: StarletteHTTPException) -> JSONResponse:
        detail = exc.detail if isinstance(exc.detail, str) else json.dumps(exc.detail)
        return JSONResponse(error_body(detail), status_code=exc.status_code,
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
        return JSONResponse(error_body("internal error; the server log has the details"),
                            status_code=500)
