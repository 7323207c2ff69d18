"""Who the work in progress is for: the request id and the API key id, as context variables.

The API sets them for each request (app/api/middleware.py, app/api/auth.py); the job queue
stores them with every job it enqueues, and the worker sets them again while it runs that job,
so the request id follows a job into the worker's log records (app/logs.py adds both to every
record). Context variables follow the request into `run_in_threadpool`, which copies them.

    with bound(request_id="r-1"):
        queue.enqueue("tabletop", payload)      # the job row carries request_id "r-1"
"""

from __future__ import annotations

import re
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from contextvars import ContextVar

current_request_id: ContextVar[str | None] = ContextVar("exemplar_request_id", default=None)
current_key_id: ContextVar[str | None] = ContextVar("exemplar_key_id", default=None)

# A client's own X-Request-ID is kept when it looks like an id (and cannot forge log lines).
_WELL_FORMED = re.compile(r"[A-Za-z0-9._:-]{1,100}")


def new_request_id() -> str:
    return uuid.uuid4().hex


def accept_request_id(value: str | None) -> str:
    """The client's id when well formed, else a new one."""
    if value and _WELL_FORMED.fullmatch(value):
        return value
    return new_request_id()


@contextmanager
def bound(*, request_id: str | None = None, key_id: str | None = None) -> Iterator[None]:
    tokens = [(current_request_id, current_request_id.set(request_id)),
              (current_key_id, current_key_id.set(key_id))]
    try:
        yield
    finally:
        for var, token in reversed(tokens):
            var.reset(token)
