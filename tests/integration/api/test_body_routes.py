"""Content limits reach a schema's validators only through BoundedJSONRoute's validation
context (app/examples/limits.py): a /v1 route with a JSON body on another route class would take
any size and depth. Every such route must be on it."""

from __future__ import annotations

from collections.abc import Iterator

from fastapi.routing import APIRoute

from app.api.bodies import BoundedJSONRoute
from app.main import create_app


def _routes(routes) -> Iterator[APIRoute]:
    for route in routes:
        if isinstance(route, APIRoute):
            yield route
        inner = getattr(route, "original_router", None) or getattr(route, "router", None)
        if inner is not None and inner is not route:
            yield from _routes(inner.routes)


def test_every_v1_route_with_a_json_body_is_bounded():
    bodies = [r for r in _routes(create_app().routes)
              if r.path.startswith("/v1") and r.body_field is not None]
    assert len(bodies) >= 10, [r.path for r in bodies]  # the walk found the included routers
    loose = [f"{sorted(r.methods)} {r.path}" for r in bodies if not isinstance(r, BoundedJSONRoute)]
    assert not loose, f"JSON bodies without content limits: {loose}"
