"""The request-context middleware (pure ASGI, so it composes with the other ASGI middleware and
costs one function call per request): gives each request an id (the client's well-formed
`X-Request-ID`, else a new one) that comes back as `X-Request-ID`, is in every log record of the
request (app/logs.py) and is stored with any job it enqueues (app/context.py); times the request
for `exemplar_http_request_duration_seconds` by route template and status; writes one access
log line (method, route, path, status, duration; never headers, so never a key).

A URL that holds a whole API key (``DELETE /v1/keys/exk_<id>_<secret>``, ``?key=...``) is
refused with 400 before any route runs: keys go in headers only, since URLs are kept by proxies,
browsers' histories and access logs. The access log line writes such a path with the key's
secret part replaced (``exk_<id>_<redacted>``)."""

from __future__ import annotations

import logging
import time

from fastapi.responses import JSONResponse

from app import context
from app.api.errors import error_body
from app.keys.store import holds_key, redact_keys
from app.metrics import HTTP_LATENCY

log = logging.getLogger("exemplar.access")

_HEADER = b"x-request-id"


class RequestContextMiddleware:
    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        given = None
        for name, value in scope.get("headers") or ():
            if name == _HEADER:
                given = value.decode("latin-1")
                break
        request_id = context.accept_request_id(given)
        token = context.current_request_id.set(request_id)
        key_token = context.current_key_id.set(None)
        status = 500
        raw_id = request_id.encode("latin-1")

        async def send_with_id(message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
                message["headers"] = [*message.get("headers", ()), (_HEADER, raw_id)]
            await send(message)

        path = scope.get("path", "")
        key_in_url = holds_key(path) or holds_key(scope.get("query_string", b"").decode("latin-1"))
        started = time.perf_counter()
        try:
            if key_in_url:
                await JSONResponse(error_body(
                    "the URL holds an API key (exk_<id>_<secret>): send keys only in the "
                    "Authorization or X-API-Key header, never in a URL, and name a key by its "
                    "id (DELETE /v1/keys/<id>). Nothing was done; a key sent in a URL may be in "
                    "a proxy's log: revoke it and create another"), status_code=400)(
                    scope, receive, send_with_id)
            else:
                await self.app(scope, receive, send_with_id)
        finally:
            elapsed = time.perf_counter() - started
            route = scope.get("route")
            template = getattr(route, "path", None) or "<unmatched>"
            HTTP_LATENCY.labels(method=scope["method"], route=template, status=str(status)).observe(elapsed)
            if log.isEnabledFor(logging.INFO):
                shown = redact_keys(path) if key_in_url else path
                log.info("%s %s %d %.1f ms", scope["method"], shown, status,
                         elapsed * 1e3, extra={"method": scope["method"], "route": template,
                                               "status": status,
                                               "duration_ms": round(elapsed * 1e3, 2)})
            context.current_key_id.reset(key_token)
            context.current_request_id.reset(token)
