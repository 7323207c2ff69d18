"""/v1/keys: create, list and revoke API keys (admin scope; `exemplar keys` does the same)."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Literal

from fastapi import APIRouter, Path, Request, status
from pydantic import BaseModel, ConfigDict, Field
from starlette.concurrency import run_in_threadpool

from app.api.bodies import BoundedJSONRoute
from app.api.deps import SessionDep
from app.api.errors import error_responses
from app.errors import Conflict
from app.keys import ApiKeyInfo, create_key, list_keys, revoke_key

KeyId = Annotated[str, Path(pattern=r"^[0-9a-f]{12}$", description="the key's id: the 12 hex "
                            "digits after `exk_` (never the whole key)")]

router = APIRouter(prefix="/v1/keys", tags=["keys"], route_class=BoundedJSONRoute)


class KeyIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    scope: Literal["read", "write", "admin"] = Field(
        description="read: GET; write: read and changes; admin: write and key management")
    name: str = Field(default="", max_length=100, description="who or what uses it")


class KeyOut(BaseModel):
    id: str = Field(description="the key's id (its visible prefix); revoke with it")
    name: str
    scope: str
    created_at: datetime | None
    revoked_at: datetime | None = None


class NewKeyOut(KeyOut):
    key: str = Field(description="the key itself: shown this once, only its hash is kept")


class KeyList(BaseModel):
    items: list[KeyOut]


def _out(info: ApiKeyInfo) -> KeyOut:
    return KeyOut(id=info.id, name=info.name, scope=info.scope, created_at=info.created_at,
                  revoked_at=info.revoked_at)


@router.post("", status_code=status.HTTP_201_CREATED, response_model=NewKeyOut, name="create_key",
             summary="Create an API key (shown once)")
async def create(body: KeyIn, session: SessionDep) -> NewKeyOut:
    key, info = await run_in_threadpool(create_key, session, scope=body.scope, name=body.name)
    return NewKeyOut(key=key, **_out(info).model_dump())


@router.get("", response_model=KeyList, name="list_keys", summary="List API keys (ids and scopes, never keys)")
async def list_all(session: SessionDep, include_revoked: bool = False) -> KeyList:
    infos = await run_in_threadpool(list_keys, session, include_revoked=include_revoked)
    return KeyList(items=[_out(i) for i in infos])


@router.delete("/{key_id}", response_model=KeyOut, name="revoke_key",
               summary="Revoke an API key",
               responses=error_responses(404, 409, s404="no such key",
                                         s409="the key making the request"))
async def revoke(key_id: KeyId, session: SessionDep, request: Request) -> KeyOut:
    """Revokes another key; a key cannot revoke itself over the API (an admin would lock itself
    out): use another admin key, or `exemplar keys revoke`. Only the id: a whole key in a URL
    is refused (400) before any route runs, since URLs end up in proxies' and servers' logs."""
    principal = getattr(request.state, "principal", None)
    if principal is not None and principal.key_id == key_id:
        raise Conflict(f"API key {key_id} is the one making this request; revoke it with another "
                       "admin key or `exemplar keys revoke`", field="key_id")
    info = await run_in_threadpool(revoke_key, session, key_id)
    verifier = getattr(request.app.state, "key_verifier", None)
    if verifier is not None:
        verifier.forget(info.id)
    return _out(info)
