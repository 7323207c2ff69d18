"""Who may use the console: the API's own key check (app/api/auth.py), with the key read from
the HttpOnly cookie the login form sets. Browsing is a read; so are the select and solve forms,
which store nothing; creating a pool and importing need a write key."""

from __future__ import annotations

from typing import Annotated
from urllib.parse import urlsplit

from fastapi import APIRouter, Form, Request
from starlette.concurrency import run_in_threadpool

from app.api.auth import CONSOLE_COOKIE, auth_required, authorize_read, authorize_write, key_verifier
from app.ui.rendering import UIRoute, redirect, render

ui_read = authorize_read
ui_write = authorize_write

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
    info = await run_in_threadpool(key_verifier(request).verify, key)
    if info is None:
        return render(request, "login.html", status_code=401, next=_safe_next(next),
                      error="That key is not valid: unknown, revoked or mistyped.")
    response = redirect(request, _safe_next(next))
    response.set_cookie(CONSOLE_COOKIE, key.strip(), httponly=True, samesite="strict",
                        path="/ui", secure=request.url.scheme == "https")
    return response


@router.post("/logout")
def logout(request: Request):
    response = redirect(request, "/ui/login")
    response.delete_cookie(CONSOLE_COOKIE, path="/ui")
    return response
