"""Who sent a request, as the history of changes (`example_events.actor`) records it: the API
key's id, or the client's address when no key was given. The API and the console both write it."""

from __future__ import annotations

from starlette.requests import Request


def actor_of(request: Request) -> str:
    """``key <id>`` for a request with an API key, ``anonymous (<address>)`` otherwise (the
    principal the auth dependency left on the request, else the socket's peer)."""
    principal = getattr(request.state, "principal", None)
    if principal is not None and principal.key_id:
        return f"key {principal.key_id}"
    client = principal.client if principal is not None else (
        request.client.host if request.client else "unknown")
    return f"anonymous ({client})"
