"""Shared pieces of the web-surface attack corpus (tests/integration/api/security)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager

import httpx

from app.keys import create_key
from app.store.db import make_engine, make_sessionmaker
from tests.integration.api.serving import Server, serve


def new_key(db_url: str, scope: str = "admin", name: str = "attacker") -> str:
    """A key written straight into the database, as `exemplar keys create` does."""
    engine = make_engine(db_url)
    try:
        with make_sessionmaker(engine)() as session:
            return create_key(session, scope=scope, name=name)[0]
    finally:
        engine.dispose()


def bearer(key: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {key}"}


def error(response: httpx.Response, status: int) -> str:
    """The ErrorOut detail of an answer that must have `status` (never a 500)."""
    assert response.status_code == status, (response.status_code, response.text[:500])
    body = response.json()
    assert set(body) >= {"detail", "field"} and isinstance(body["detail"], str), body
    return body["detail"]


def strict_json(line: str):
    """json.loads that refuses NaN/Infinity, as any other JSON parser does."""
    def refuse(name: str):
        raise ValueError(f"{name} is not JSON")
    return json.loads(line, parse_constant=refuse)


def raw_json(client: httpx.Client, method: str, path: str, body: bytes, **kw) -> httpx.Response:
    """Send `body` as is (json= would refuse to encode NaN or a lone surrogate)."""
    return client.request(method, path, content=body,
                          headers={"content-type": "application/json", **kw.pop("headers", {})},
                          **kw)


@contextmanager
def exemplar_serve(db_url: str, **env_extra: str) -> Iterator[Server]:
    """`exemplar serve` on a free loopback port, as `make run` starts the API; the EXEMPLAR_*
    environment is only what is given."""
    with serve(db_url, env=env_extra, operator=True) as server:
        yield server
