"""Who may use the console: the API's own key check (app/api/auth.py), with the key read from
the HttpOnly cookie the login form sets. Browsing is a read. Whatever the API's POST needs a
write key for needs one here too, because it stores something: running a selection or a solve
(LLM calls and their cache rows, a tabletop job), creating, deleting and importing. A read key
sees those forms and a 403 page naming the scope when it sends one.

Failed sign-ins are rate limited per client address with the API's invalid keys, in one bucket
kept in the database so that it holds across replicas (EXEMPLAR_RATE_LIMIT_FAILED_AUTH_PER_MINUTE;
past it 429 with Retry-After, before the key is even looked up: `verify_key_limited`)."""

from __future__ import annotations

import math
from typing import Annotated
from urllib.parse import urlsplit

from fastapi import APIRouter, Form, HTTPException, Request

from app.api.auth import (
    CONSOLE_COOKIE,
    auth_required,
    authorize_read,
    authorize_write,
    verify_key_limited,
)
from app.keys.store import scope_allows
from app.ui.rendering import UIRoute, redirect, render

ui_read = authorize_read
ui_write = authorize_write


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
    try:  # the API's limit on invalid keys, kept in the database: it holds across replicas
        info = await verify_key_limited(request, key)
    except HTTPException as exc:
        if exc.status_code != 429:
            raise
        return _too_many(request, next, float((exc.headers or {}).get("Retry-After", 60)))
    if info is None:
        return render(request, "login.html", status_code=401, next=_safe_next(next),
                      error="That key is not valid: unknown, revoked or mistyped.")
    response = redirect(request, _safe_next(next))
    response.set_cookie(CONSOLE_COOKIE, key.strip(), httponly=True, samesite="strict",
                        path="/ui", secure=request.url.scheme == "https")
    return response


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
