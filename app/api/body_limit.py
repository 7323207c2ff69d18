"""A pure ASGI middleware that refuses request bodies over a size limit with 413.

The limit depends on the route class: an import file (``/v1/pools/{name}/import`` and the
console's import form) may be `EXEMPLAR_MAX_IMPORT_BYTES`, every other body
`EXEMPLAR_MAX_BODY_BYTES` (`BodyLimits.of(settings)`).

A declared ``Content-Length`` over the limit is refused before the app runs; a body without one
(chunked) is counted as it streams and refused once it passes the limit, before the app sees the
chunk that crossed it. Pure ASGI (no ``BaseHTTPMiddleware``): it adds one header lookup per
request and no task or queue per request.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from fastapi import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.api.errors import error_body
from app.config import Settings

IMPORT_PATH = re.compile(r"^/(v1|ui)/pools/[^/]+/import/?$")


@dataclass(frozen=True)
class BodyLimits:
    """The largest body of each route class, and the setting that says so."""

    body_bytes: int
    import_bytes: int

    @classmethod
    def of(cls, settings: Settings) -> BodyLimits:
        return cls(settings.limits.max_body_bytes, settings.limits.max_import_bytes)

    def for_path(self, path: str) -> tuple[int, str]:
        if IMPORT_PATH.match(path):
            return self.import_bytes, "EXEMPLAR_MAX_IMPORT_BYTES"
        return self.body_bytes, "EXEMPLAR_MAX_BODY_BYTES"


class BodyTooLarge(HTTPException):
    """Raised from ``receive`` mid-body. An HTTPException so that FastAPI's body parsing passes it
    on (it turns other exceptions into a 400) and the error handlers answer 413 with it."""

    def __init__(self, detail: str) -> None:
        super().__init__(status_code=413, detail=detail)


class BodyLimitMiddleware:
    def __init__(self, app: ASGIApp, *, limits: BodyLimits, response_class=None) -> None:
        from fastapi.responses import JSONResponse

        self.app = app
        self.limits = limits
        self.response_class = response_class or JSONResponse

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        max_bytes, setting = self.limits.for_path(scope.get("path", ""))

        def describe(size: str) -> str:
            return f"request body is {size} bytes; the limit is {max_bytes:,} ({setting})"
        declared = None
        for key, value in scope["headers"]:
            if key == b"content-length":
                declared = value
                break
        if declared is not None:
            if declared.isdigit() and int(declared) > max_bytes:
                await self.response_class(error_body(describe(f"{int(declared):,}")),
                                          status_code=413)(scope, receive, send)
                return
            # A truthful Content-Length bounds the body: the server refuses to read past it.
            if declared.isdigit():
                await self.app(scope, receive, send)
                return

        received = 0
        response_started = False

        async def counting_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > max_bytes:
                    raise BodyTooLarge(describe(f"over {max_bytes:,}"))
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal response_started
            if message["type"] == "http.response.start":
                response_started = True
            await send(message)

        try:
            await self.app(scope, counting_receive, tracking_send)
        except BodyTooLarge as exc:
            if response_started:  # the app answered already; nothing to add
                return
            await self.response_class(error_body(exc.detail), status_code=413)(scope, receive, send)
