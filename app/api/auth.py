"""API keys and request rates, checked by a dependency on every /v1 router.

Why a FastAPI dependency and not an ASGI middleware: the dependency is declared on the routers
(`app.include_router(..., dependencies=AUTH)`), so openapi.yaml documents the two security
schemes (`Authorization: Bearer` and `X-API-Key`) and the 401/403/429 answers of every operation
that needs a key, while /healthz, /readyz, /metrics, /docs and /openapi.json, on routers without
it, stay open by construction. It runs after routing, so it knows the route (admin routes ask
for more), and its 401/403/429 go through the app's error handlers like every other error.

Who needs a key (`EXEMPLAR_AUTH`): `on` always, `off` never, `auto` (the default) when the
server listens on a non-loopback address (`EXEMPLAR_HOST`, what `exemplar serve` binds), or a
request reaches it through one (an app started by other means, e.g. plain `uvicorn --host`).
The scope a request needs: read for GET/HEAD/OPTIONS, write for other methods, admin on routes
that ask for it (key management). Without auth every client is anonymous; rate limits then go by
client address (`EXEMPLAR_RATE_LIMIT_ANONYMOUS_PER_MINUTE`). The buckets are kept in the
database, so that every replica counts against the same limit (app/api/ratelimit.py). A client
address that sends invalid keys gets 429 past `EXEMPLAR_RATE_LIMIT_FAILED_AUTH_PER_MINUTE`
(`verify_key_limited`, which the console's login calls too).
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass

from fastapi import Depends, HTTPException, Request, Security
from fastapi.security import APIKeyHeader, HTTPAuthorizationCredentials, HTTPBearer
from starlette.concurrency import run_in_threadpool

from app import context
from app.api.errors import ErrorOut
from app.api.ratelimit import rate_limits, too_many
from app.config import Settings
from app.keys.store import MISS, ApiKeyInfo, KeyVerifier, scope_allows

_bearer = HTTPBearer(auto_error=False, scheme_name="bearer",
                     description="`Authorization: Bearer <key>`; create one with "
                                 "`exemplar keys create --scope read|write|admin`")
_api_key = APIKeyHeader(name="X-API-Key", auto_error=False, scheme_name="apiKey",
                        description="the same key in an `X-API-Key` header")

CONSOLE_COOKIE = "exemplar_key"
_READ_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
_CHALLENGE = {"WWW-Authenticate": 'Bearer realm="exemplar"'}

AUTH_RESPONSES = {
    401: {"model": ErrorOut, "description": "no API key, or one that is unknown or revoked"},
    403: {"model": ErrorOut, "description": "the API key's scope does not allow this operation"},
    429: {"model": ErrorOut, "description": "too many requests for this key (see Retry-After), "
                                            "or too many of its jobs queued or running"},
}


@dataclass(frozen=True)
class Principal:
    """Who sent a request: a key (id, scope) or, with auth off, an anonymous client address."""

    key_id: str | None
    scope: str | None
    client: str


def is_loopback(host: str) -> bool:
    """127.0.0.0/8, ::1 and localhost are loopback; anything else, 0.0.0.0 included, is not."""
    host = host.strip().strip("[]").lower()
    if host == "localhost" or host.endswith(".localhost"):
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def is_console_path(path: str) -> bool:
    return path == "/ui" or path.startswith("/ui/")


def auth_required(settings: Settings, server_host: str | None = None) -> bool:
    """Whether requests need a key: see the module docstring. `server_host` is the local address
    a request came in on (ASGI `server`), used when it is an IP address."""
    if settings.auth.mode != "auto":
        return settings.auth.mode == "on"
    if not is_loopback(settings.server.host):
        return True
    if server_host:
        try:
            return not ipaddress.ip_address(server_host.strip("[]")).is_loopback
        except ValueError:
            return False  # a name (a test client's "testserver"): the setting decides
    return False


def _state(request: Request, name: str, make):
    value = getattr(request.app.state, name, None)
    if value is None:
        value = make()
        setattr(request.app.state, name, value)
    return value


def key_verifier(request: Request) -> KeyVerifier:
    return _state(request, "key_verifier",
                  lambda: KeyVerifier(request.app.state.services.sessions))


def client_address(request: Request) -> str:
    """The client's address: the TCP peer's, or what a trusted proxy said it was
    (EXEMPLAR_TRUSTED_PROXIES; app/api/proxies.py)."""
    return request.client.host if request.client else "unknown"


_INVALID = ("the API key is not valid: unknown, revoked or mistyped (keys look like "
            "exk_<12 hex digits>_<43 characters>)")


async def verify_key_limited(request: Request, key: str) -> ApiKeyInfo | None:
    """The key's record, or None when it is not valid; a client address that sent more than
    EXEMPLAR_RATE_LIMIT_FAILED_AUTH_PER_MINUTE invalid keys (here or at the console's login)
    gets 429 instead, and is not looked up again until its bucket refills."""
    settings: Settings = request.app.state.services.settings
    per_minute = settings.auth.rate_limit_failed_auth_per_minute
    client = client_address(request)
    bucket = f"authfail:{client}"
    limits = rate_limits(request)
    verifier = key_verifier(request)
    info = verifier.verify_cached(key)
    if info is MISS:
        # While the address is refused, no key of it is looked up (a key this process has
        # seen lately is still known without one, so its owner behind the same address goes on).
        waiting = limits.refused_for(bucket) if per_minute > 0 else 0.0
        if waiting > 0:
            raise too_many(f"client {client}", per_minute, waiting, "invalid API keys")
        info = await run_in_threadpool(verifier.verify, key)  # off the event loop
    if not isinstance(info, ApiKeyInfo):
        await limits.check(bucket, per_minute, who=f"client {client}", what="invalid API keys")
        return None
    return info


async def _authenticate(request: Request, need: str | None, bearer, api_key) -> Principal:
    settings: Settings = request.app.state.services.settings
    client = client_address(request)
    server = request.scope.get("server")
    if not auth_required(settings, server[0] if server else None):
        principal = Principal(None, None, client)
        bucket, per_minute = f"client:{client}", settings.auth.rate_limit_anonymous_per_minute
    else:
        key = bearer.credentials if bearer is not None else api_key
        if not key and is_console_path(request.url.path):
            # A browser cannot send the headers: the console's login form stores the key in an
            # HttpOnly cookie, honoured for the console's own routes only (never for /v1).
            key = request.cookies.get(CONSOLE_COOKIE)
        if not key:
            raise HTTPException(401, "this server needs an API key: send `Authorization: Bearer "
                                "<key>` or `X-API-Key: <key>` (an operator creates one with "
                                "`exemplar keys create --scope read|write|admin`)",
                                headers=_CHALLENGE)
        info = await verify_key_limited(request, key)
        if info is None:
            raise HTTPException(401, _INVALID, headers={
                "WWW-Authenticate": 'Bearer realm="exemplar", error="invalid_token"'})
        need = need or ("read" if request.method in _READ_METHODS else "write")
        if not scope_allows(info.scope, need):
            raise HTTPException(403, f"API key {info.id} has scope {info.scope!r}; "
                                f"{request.method} {request.url.path} needs {need!r} (create a "
                                f"key with `exemplar keys create --scope {need}`)")
        principal = Principal(info.id, info.scope, client)
        bucket, per_minute = f"key:{info.id}", settings.auth.rate_limit_per_minute
    who = f"API key {principal.key_id}" if principal.key_id else f"client {client}"
    await rate_limits(request).check(bucket, per_minute, who=who)
    request.state.principal = principal
    context.current_key_id.set(principal.key_id)
    return principal


# Async on purpose: the key id it sets in the context must reach the route (a sync dependency
# runs in a worker thread, whose context changes are lost).
async def authorize(
    request: Request,
    bearer: HTTPAuthorizationCredentials | None = Security(_bearer),
    api_key: str | None = Security(_api_key),
) -> Principal:
    """read for GET/HEAD/OPTIONS, write for the rest."""
    return await _authenticate(request, None, bearer, api_key)


async def authorize_admin(
    request: Request,
    bearer: HTTPAuthorizationCredentials | None = Security(_bearer),
    api_key: str | None = Security(_api_key),
) -> Principal:
    return await _authenticate(request, "admin", bearer, api_key)


async def authorize_metrics(
    request: Request,
    bearer: HTTPAuthorizationCredentials | None = Security(_bearer),
    api_key: str | None = Security(_api_key),
) -> Principal | None:
    """/metrics: open unless EXEMPLAR_METRICS_REQUIRE_KEY (then any key, when auth is on)."""
    if not request.app.state.services.settings.auth.metrics_require_key:
        return None
    return await _authenticate(request, "read", bearer, api_key)


async def authorize_read(
    request: Request,
    bearer: HTTPAuthorizationCredentials | None = Security(_bearer),
    api_key: str | None = Security(_api_key),
) -> Principal:
    """read whatever the method: the console's forms that only look (select, solve) POST."""
    return await _authenticate(request, "read", bearer, api_key)


async def authorize_write(
    request: Request,
    bearer: HTTPAuthorizationCredentials | None = Security(_bearer),
    api_key: str | None = Security(_api_key),
) -> Principal:
    return await _authenticate(request, "write", bearer, api_key)


AUTH = [Depends(authorize)]
ADMIN = [Depends(authorize_admin)]
