"""`LLMProvider`: the one way to get the configured LLM, in the app or outside it."""

from __future__ import annotations

import logging
import threading
from typing import TYPE_CHECKING, Any

from app.llm.client import OpenAICompatClient
from app.llm.completion import LLM, Api, Dialect
from app.llm.embedded import EmbeddedServer
from app.llm.store import LLMStore, MemoryLLMStore

if TYPE_CHECKING:
    from collections.abc import Callable

    from sqlalchemy.orm import Session, sessionmaker

    from app.config import LLMSettings
    from app.protocols import LanguageModel

log = logging.getLogger(__name__)


class LLMProvider:
    """Builds the configured `LLM` once, on first `get()` (or at once with `start()`), and
    closes it with `close()`. Each process has one, in its `app.services.Services`, so that a
    process starts the embedded model only if something needs the LLM, and only once. A
    one-off tool without `Services` uses it as a context manager. With no
    `EXEMPLAR_LLM_BASE_URL`, the first `get()` starts the embedded model (blocking until it
    answers); `close()` stops it. `LLMProvider.of(llm)` hands out an LLM built elsewhere (its
    owner closes it).

        provider = LLMProvider(get_settings().llm, session_factory=sessions)
        provider.get().complete("1 + 1 =", role="probe", max_tokens=2).text

        with LLMProvider(settings.llm, store=MemoryLLMStore()) as provider:
            llm = provider.get()

    The calls are cached and counted in `store`, else in the database of `session_factory`,
    else in memory.
    """

    def __init__(self, settings: LLMSettings | None = None, *, store: LLMStore | None = None,
                 session_factory: sessionmaker[Session] | None = None) -> None:
        self._settings = settings
        self._store = store
        self._session_factory = session_factory
        self._llm: LanguageModel | None = None
        self._owned = True
        self._lock = threading.Lock()
        self.last_error: str | None = None

    @classmethod
    def of(cls, llm: LanguageModel) -> LLMProvider:
        provider = cls()
        provider._llm, provider._owned = llm, False
        return provider

    @property
    def endpoint(self) -> str:
        """The base URL this process's LLM calls go to ("embedded" before an embedded model
        has started)."""
        if self._llm is not None:
            client = _client_of(self._llm)
            return (client.base_url if client is not None else "") or "external"
        configured = (self._settings.base_url if self._settings is not None else None) or ""
        return configured.strip() or "embedded"

    @property
    def started(self) -> bool:
        return self._llm is not None

    def get(self) -> LanguageModel:
        if self._llm is None:
            with self._lock:
                if self._llm is None:
                    try:
                        self._llm = self._build()
                    except Exception as exc:
                        self.last_error = f"{type(exc).__name__}: {exc}"
                        raise
                    self.last_error = None
        return self._llm

    def start(self) -> bool:
        """Start now (the app's eager start); logs and returns False on failure, so the service
        comes up without its LLM and `get()` tries again on first use."""
        try:
            self.get()
        except Exception:  # noqa: BLE001 - the rest of the service must still start
            log.exception("the LLM did not start; calls will retry the start")
            return False
        return True

    def readiness(self) -> dict[str, Any]:
        """For /readyz: not started yet counts as ready (it starts on first use)."""
        if self._llm is None:
            if self.last_error:
                return {"ok": False, "started": False, "endpoint": self.endpoint,
                        "error": self.last_error[:300]}
            return {"ok": True, "started": False, "endpoint": self.endpoint}
        try:
            client = _client_of(self._llm)
            if client is None:
                raise TypeError(f"{type(self._llm).__name__} has no HTTP client to probe")
            models = client.models(timeout_s=3.0)
        except Exception as exc:  # noqa: BLE001 - report, do not raise
            return {"ok": False, "started": True, "endpoint": self.endpoint,
                    "error": str(exc)[:200]}
        return {"ok": True, "started": True, "endpoint": self.endpoint, "model": self._llm.model,
                "served": models[:5]}

    def close(self) -> None:
        with self._lock:
            llm, self._llm = self._llm, None
        if llm is not None and self._owned:
            llm.close()

    def __enter__(self) -> LLMProvider:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- building --------------------------------------------------------------------------

    def _build(self) -> LLM:
        settings = self._settings
        if settings is None:
            from app.config import get_settings

            settings = get_settings().llm
        store = self._store
        if store is None:
            if self._session_factory is not None:
                from app.llm.sql_store import SqlLLMStore

                store = SqlLLMStore(self._session_factory)
            else:
                store = MemoryLLMStore()
        base_url = (settings.base_url or "").strip()
        model = settings.model.strip()
        dialect: Dialect = settings.dialect or "openai"
        concurrency = settings.max_concurrency
        on_close: list[Callable[[], None]] = []
        if not base_url:
            server = EmbeddedServer(
                settings.embedded_model_path or None,
                n_threads=settings.embedded_threads,
                n_ctx=settings.embedded_ctx,
                startup_timeout_s=settings.embedded_startup_timeout_s,
                extra_buffers=settings.embedded_extra_buffers,
            )
            base_url = server.start()
            on_close.append(server.stop)
            model = server.model
            dialect = "llama_cpp"
            concurrency = 1  # one llama.cpp context: extra requests would only queue inside the server
        try:
            return _assemble(settings, store, base_url, model, dialect, concurrency, on_close)
        except BaseException:
            for close in on_close:
                close()
            raise


def _assemble(settings: LLMSettings, store: LLMStore, base_url: str, model: str, dialect: Dialect,
              concurrency: int, on_close: list[Callable[[], None]]) -> LLM:
    client = OpenAICompatClient(
        base_url,
        api_key=settings.api_key or None,
        timeout_s=settings.timeout_s,
        max_concurrency=concurrency,
        retries=settings.retries,
        backoff_s=settings.backoff_s,
    )
    if not model:
        models = client.models()
        if not models:
            client.close()
            raise ValueError(f"{base_url} serves no model; set EXEMPLAR_LLM_MODEL")
        model = models[0]
        log.info("EXEMPLAR_LLM_MODEL not set: using %s, the first model %s serves", model, base_url)
    api: Api = settings.api
    return LLM(client, model=model, store=store, dialect=dialect, api=api,
               extra_body=settings.extra_body, cache=settings.cache, cut_loops=settings.cut_loops,
               on_close=on_close)


def _client_of(llm: LanguageModel) -> OpenAICompatClient | None:
    """The HTTP client behind an LLM (an `LLM`, or a wrapper that hands out its attributes);
    None for a test double that has none."""
    client = getattr(llm, "client", None)
    return client if isinstance(client, OpenAICompatClient) else None
