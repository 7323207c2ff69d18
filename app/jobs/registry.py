"""Which function runs which kind of job.

A handler takes a `JobContext` and returns the job's result: a dict, or a `JobOutput` when it
also has images. It raises `JobCancelled` when it stops for a cancel (see
`JobContext.raise_if_cancelled`), `RetryableJobError` for a failure worth another attempt, and
anything else for a failure that is final.

The queue knows no kind of its own: the service's kinds are listed in `app.job_kinds` as
"module:function" (so that a worker imports PyBullet or the embedder only when it runs such a
job) and registered when `exemplar worker` starts. Another package adds a kind with
`register_handler` at import time (modules named in the `EXEMPLAR_WORKER_HANDLER_MODULES`
setting are imported when the worker starts):

    @register_handler("echo")
    def run_echo(ctx: JobContext) -> dict:
        ctx.report_progress({"done": 1, "total": 1})
        return {"echo": ctx.payload}
"""

from __future__ import annotations

import importlib
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any


class JobCancelled(Exception):
    """Raised inside a handler to stop because the job's cancellation was requested."""


class RetryableJobError(Exception):
    """A failure that another attempt may not have (a transient outage, say)."""


@dataclass
class JobOutput:
    """A handler's result with PNG images; the images are served at /v1/jobs/{id}/images/{name}."""

    result: dict[str, Any]
    images: dict[str, bytes] = field(default_factory=dict)


@dataclass
class JobContext:
    """What a handler sees of its job, and the worker's shared resources (`services`: database
    sessions, LLM, sandbox pools, embedder). `cancel_event` is set when the job is cancelled,
    when the worker lost its lease, or when the worker shuts down."""

    job_id: str
    kind: str
    payload: dict[str, Any]
    attempt: int
    worker_id: str
    services: Any = None  # the worker's `app.services.Services`
    cancel_event: threading.Event = field(default_factory=threading.Event)
    _report: Callable[[Mapping[str, Any]], None] | None = None

    @property
    def cancelled(self) -> bool:
        return self.cancel_event.is_set()

    def raise_if_cancelled(self) -> None:
        if self.cancel_event.is_set():
            raise JobCancelled(self.job_id)

    def report_progress(self, progress: Mapping[str, Any]) -> None:
        """Store the job's progress now (it replaces the previous value)."""
        if self._report is not None:
            self._report(dict(progress))


Handler = Callable[[JobContext], "dict[str, Any] | JobOutput"]

_registered: dict[str, Handler | str] = {}
_lock = threading.Lock()


def register_handler(kind: str, handler: Handler | str | None = None):
    """Register `handler` (a callable or "module:function") for `kind`; usable as a decorator."""

    def _register(fn: Handler | str) -> Handler | str:
        with _lock:
            _registered[kind] = fn
        return fn

    return _register if handler is None else _register(handler)


def registered_kinds() -> list[str]:
    with _lock:
        return sorted(_registered)


def get_handler(kind: str) -> Handler:
    """The callable for `kind`, imported on first use; KeyError for an unknown kind."""
    with _lock:
        entry = _registered[kind]
    if isinstance(entry, str):
        module_name, _, attr = entry.partition(":")
        entry = getattr(importlib.import_module(module_name), attr)
        with _lock:
            _registered[kind] = entry
    return entry


def import_handler_modules(modules: list[str] | tuple[str, ...]) -> None:
    for name in modules:
        if name:
            importlib.import_module(name)
