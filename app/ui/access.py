"""Who may use the console: the API's own key check (app/api/auth.py), with the key read from
the HttpOnly cookie the login form sets. Browsing is a read. Whatever the API's POST needs a
write key for needs one here too, because it stores something: running a selection or a solve
(LLM calls and their cache rows, a tabletop job), creating, deleting and importing. A read key
sees those forms and a 403 page naming the scope when it sends one.

Failed sign-ins are rate limited per client address in this process (a burst of
LOGIN_FAILURES_PER_MINUTE, then that many a minute; past it 429 with Retry-After, before the
key is even looked up), through app/core/ratelimit.py's token buckets."""

from __future__ import annotations

import math
import time
from typing import Annotated
from urllib.parse import urlsplit

from fastapi import APIRouter, Form, HTTPException, Request
from starlette.concurrency import run_in_threadpool

from app.api.auth import (
    CONSOLE_COOKIE,
    auth_required,
    authorize_read,
    authorize_write,
    key_verifier,
)
from app.core.ratelimit import RateLimiter
from app.keys.service import scope_allows
from app.ui.rendering import UIRoute, redirect, render

ui_read = authorize_read
ui_write = authorize_write
LOGIN_FAILURES_PER_MINUTE = 10


def require_write(request: Request) -> None:
    """In a read route that is about to store something (a GET that runs a selection): 403
    unless the signed-in key may write (no key: the server needs none)."""
    principal = getattr(request.state, "principal", None)
    scope = getattr(principal, "scope", None)
    if scope is not None and not scope_allows(scope, "write"):
        raise HTTPException(403, f"API key {principal.key_id} has scope {scope!r}; running this "
                            "stores LLM calls and needs 'write' (create a key with `exemplar "
                            "keys create --scope write`)")

router = APIRouter(prefix="/ui", route_class=UIRoute, include_in_schema=False)


def auth_on(request: Request) -> bool:
    server = request.scope.get("server")
    return auth_required(request.app.state.services.settings, server[0] if server else None)


def _safe_next(target: str | None) -> str:
    """Only a console path of this server (no scheme or host: no open redirect)."""
    parts = urlsplit(target or "")
    if parts.scheme or parts.netloc or not parts.path.startswith("/ui") or parts.path.startswith("//"):
        return "/ui"
    return parts.path + (f"?{parts.query}" if parts.query else "")


@router.get("/login")
def login_page(request: Request, next: str = "/ui"):
    return render(request, "login.html", next=_safe_next(next), error=None)


@router.post("/login")
async def login(request: Request, key: Annotated[str, Form(max_length=200)],
                next: Annotated[str, Form()] = "/ui"):
    limiter, blocked = _login_failures(request)
    client = request.client.host if request.client else "unknown"
    now = time.monotonic()
    if blocked.get(client, 0.0) > now:  # refused before its key is even looked up
        return _too_many(request, next, blocked[client] - now)
    info = await run_in_threadpool(key_verifier(request).verify, key)
    if info is None:
        if (wait_s := limiter.take(client, now=now)) > 0:
            if len(blocked) > 10_000:
                blocked.clear()
            blocked[client] = now + wait_s
            return _too_many(request, next, wait_s)
        return render(request, "login.html", status_code=401, next=_safe_next(next),
                      error="That key is not valid: unknown, revoked or mistyped.")
    response = redirect(request, _safe_next(next))
    response.set_cookie(CONSOLE_COOKIE, key.strip(), httponly=True, samesite="strict",
                        path="/ui", secure=request.url.scheme == "https")
    return response


def _login_failures(request: Request) -> tuple[RateLimiter, dict[str, float]]:
    """The app's bucket of failures per client, and until when each refused client waits."""
    state = request.app.state
    if getattr(state, "ui_login_failures", None) is None:
        state.ui_login_failures = (RateLimiter(LOGIN_FAILURES_PER_MINUTE), {})
    return state.ui_login_failures


def _too_many(request: Request, next: str, wait_s: float):
    retry = max(1, math.ceil(wait_s))
    response = render(request, "login.html", status_code=429, next=_safe_next(next),
                      error=f"Too many failed sign-ins from this address: try again in {retry} s.")
    response.headers["Retry-After"] = str(retry)
    return response


@router.post("/logout")
def logout(request: Request):
    response = redirect(request, "/ui/login")
    response.delete_cookie(CONSOLE_COOKIE, path="/ui")
    return response
