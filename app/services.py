"""The process's shared resources, built in one place and closed by one call.

`build_services(settings)` gives a `Services`: the settings, the database engine and its
sessions, the job queue, the embedder, the LLM provider, the math and tabletop sandbox pools
and the selection service. The API's lifespan, `exemplar worker` and every CLI command build
one; routes get its parts through `app.api.deps`, job handlers through `JobContext.services`.
Nothing here starts work at construction: the embedder loads, the LLM starts and the sandbox
pools fork their warm parents on first use (or when the caller asks, e.g. the API's eager LLM).

    with build_services() as services:
        services.selection.select("math", "How many pens?")
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

from sqlalchemy import Engine, text
from sqlalchemy.orm import Session, sessionmaker

from app.config import Settings, get_settings
from app.protocols import Encoder, LLMSource

if TYPE_CHECKING:
    from app.jobs.queue import JobQueue
    from app.sandbox.host import RoutedSandbox, Sandbox
    from app.selection.selector import SelectionService

T = TypeVar("T")


class Services:
    """One per process. Thread-safe: each lazy part is built once, under its own lock."""

    def __init__(self, settings: Settings, *, embedder: Encoder | None = None,
                 llm: LLMSource | None = None, math_sandbox: RoutedSandbox | None = None,
                 tabletop_sandbox: Sandbox | None = None) -> None:
        """`embedder`, `llm` and the pools, when given, replace the ones the settings describe
        (tests, benchmarks with a fixed endpoint). The caller keeps the pools: `close()` leaves
        a pool it was given running, for its owner to close."""
        from app.jobs.queue import JobQueue
        from app.llm import LLMProvider
        from app.store.db import make_engine, make_sessionmaker

        self.settings = settings
        self.engine: Engine = make_engine(settings.database.url, echo=settings.database.echo)
        self.sessions: sessionmaker[Session] = make_sessionmaker(self.engine)
        self.queue: JobQueue = JobQueue(self.engine, max_active_per_key=settings.auth.max_active_jobs_per_key)
        self.llm: LLMSource = llm if llm is not None else LLMProvider(settings.llm, session_factory=self.sessions)
        self._parts: dict[str, Any] = {}
        self._borrowed: set[str] = set()
        for name, part in (("embedder", embedder), ("math_sandbox", math_sandbox), ("tabletop_sandbox", tabletop_sandbox)):
            if part is not None:
                self._parts[name] = part
                self._borrowed.add(name)
        self._locks: dict[str, threading.Lock] = {}
        self._locks_lock = threading.Lock()
        self._closed = False

    # --- lazy parts ------------------------------------------------------------------------

    def _part(self, name: str, make: Callable[[], T]) -> T:
        part: T | None = self._parts.get(name)
        if part is not None:
            return part
        with self._locks_lock:
            lock = self._locks.setdefault(name, threading.Lock())
        # One lock per part: building one part may need another (selection needs the
        # embedder) without taking the same lock twice.
        with lock:
            if name not in self._parts:
                if self._closed:
                    raise RuntimeError("these services are closed")
                self._parts[name] = make()
            built: T = self._parts[name]
            return built

    def use(self, name: str, part: Any) -> None:
        """Put `part` in place of a lazy one before its first use (benchmarks that select with
        stand-in LLM features, say)."""
        self._parts[name] = part

    def loaded(self, name: str) -> Any:
        """A part if it has been built, else None (readiness, close)."""
        return self._parts.get(name)

    @property
    def embedder(self) -> Encoder:
        """The encoder the settings name (local: ~1 s and 90 MB to load; see
        `app.embedders.loading.embedder_from_settings`)."""
        from app.embedders.loading import embedder_from_settings

        def load() -> Encoder:
            encoder: Encoder = embedder_from_settings(self.settings)
            return encoder

        return self._part("embedder", load)

    @property
    def math_sandbox(self) -> RoutedSandbox:
        """The math sandbox (routed lite / numpy / sympy pools), started on first run."""
        from app.sandbox.execution import make_math_sandbox

        return self._part("math_sandbox", lambda: make_math_sandbox(self.settings))

    @property
    def python_sandbox(self) -> Sandbox:
        """The python domain's sandbox (app/domains/python_profile.py), started on first run."""
        from app.domains.python_profile import make_python_sandbox

        return self._part("python_sandbox", lambda: make_python_sandbox(self.settings))

    @property
    def tabletop_sandbox(self) -> Sandbox:
        """Warm sandboxes holding a PyBullet scene, for robot programs."""
        from app.tabletop.execution import make_tabletop_sandbox

        def make() -> Sandbox:
            pool: Sandbox = make_tabletop_sandbox(self.settings)
            return pool

        return self._part("tabletop_sandbox", make)

    @property
    def selection(self) -> SelectionService:
        """The selection service: pool-matrix and question-feature caches for this process."""
        from app.selection import build_service

        return self._part("selection", lambda: build_service(self))

    # --- health and shutdown ---------------------------------------------------------------

    def readiness(self) -> dict[str, dict[str, Any]]:
        """Each component's state for /readyz: database, embedder, LLM, sandbox."""
        from app.sandbox import isolation_status

        checks: dict[str, dict[str, Any]] = {}
        try:
            with self.engine.connect() as conn:
                conn.execute(text("SELECT 1"))
            checks["database"] = {"ok": True, "backend": self.engine.dialect.name}
        except Exception as exc:  # noqa: BLE001 - report, do not crash
            checks["database"] = {"ok": False, "error": str(exc)[:200]}
        embedder = self.loaded("embedder")
        checks["embedder"] = ({"ok": True, "model": embedder.name, "dim": embedder.dim}
                              if embedder is not None else {"ok": False, "error": "loading"})
        checks["llm"] = _probe(self.llm.readiness)
        checks["sandbox"] = _probe(lambda: isolation_status(self.math_sandbox))
        return checks

    def close(self) -> None:
        """Stop what was started (LLM server, sandbox parents) and release the database."""
        self._closed = True
        for name in ("math_sandbox", "python_sandbox", "tabletop_sandbox"):
            pool = self._parts.pop(name, None)
            if pool is not None and name not in self._borrowed:
                _quietly(pool.close)
        self._parts.pop("selection", None)
        _quietly(self.llm.close)
        self.engine.dispose()

    def __enter__(self) -> Services:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def build_services(settings: Settings | None = None, *, embedder: Encoder | None = None,
                   llm: LLMSource | None = None, math_sandbox: RoutedSandbox | None = None,
                   tabletop_sandbox: Sandbox | None = None) -> Services:
    """The services the settings describe (`get_settings()` when none are given); the parts
    given replace the configured ones, as in `Services`."""
    return Services(settings or get_settings(), embedder=embedder, llm=llm, math_sandbox=math_sandbox,
                    tabletop_sandbox=tabletop_sandbox)


def migrate_database(settings: Settings, revision: str = "head") -> None:
    """The process's database brought to `revision` (`app.store.migrate.upgrade`); a pgvector
    column it creates is sized for the configured encoder, read from the model's files only then."""
    from app.embedders.loading import model_dim
    from app.store.migrate import upgrade

    upgrade(settings.database.url, revision, embedding_dim=lambda: model_dim(settings.embedding.model))


def _probe(probe: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    try:
        return probe()
    except Exception as exc:  # noqa: BLE001 - a broken probe is a not-ready component
        return {"ok": False, "error": str(exc)[:200]}


def _quietly(close: Callable[[], Any]) -> None:
    try:
        close()
    except Exception:  # noqa: BLE001 - closing the rest matters more
        import logging

        logging.getLogger("exemplar").exception("closing %s failed", close)
