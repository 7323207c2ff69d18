"""Building the configured `LLM` from settings, in the app or outside it."""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

from app.llm.client import OpenAICompatClient
from app.llm.embedded import EmbeddedServer
from app.llm.store import LLMStore, MemoryLLMStore

if TYPE_CHECKING:
    from app.config import Settings
    from app.protocols import LanguageModel

log = logging.getLogger(__name__)

def setting(settings: Settings, name: str) -> Any:
    """A setting's value, secrets unwrapped (every LLM knob is a field of `app.config.Settings`)."""
    value = getattr(settings, name)
    if hasattr(value, "get_secret_value"):
        value = value.get_secret_value()
    return value


def build_llm(settings: Settings | None = None, *, store: LLMStore | None = None, session_factory: Any = None):
    """The `LLM` the settings describe. With no `llm_base_url`, starts the embedded model
    (blocking until it answers) and stops it again on `llm.close()`."""
    if settings is None:
        from app.config import get_settings

        settings = get_settings()
    if store is None:
        if session_factory is not None:
            from app.llm.sql_store import SqlLLMStore

            store = SqlLLMStore(session_factory)
        else:
            store = MemoryLLMStore()

    base_url = str(setting(settings, "llm_base_url") or "").strip()
    model = str(setting(settings, "llm_model") or "").strip()
    dialect = str(setting(settings, "llm_dialect") or "").strip()
    concurrency = int(setting(settings, "llm_max_concurrency"))
    on_close = []
    if not base_url:
        server = EmbeddedServer(
            setting(settings, "llm_embedded_model_path") or None,
            n_threads=int(setting(settings, "llm_embedded_threads")),
            n_ctx=int(setting(settings, "llm_embedded_ctx")),
            startup_timeout_s=float(setting(settings, "llm_embedded_startup_timeout_s")),
            extra_buffers=str(setting(settings, "llm_embedded_extra_buffers")),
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


def _assemble(settings, store, base_url, model, dialect, concurrency, on_close):
    from app.llm.service import LLM

    client = OpenAICompatClient(
        base_url,
        api_key=str(setting(settings, "llm_api_key") or "") or None,
        timeout_s=float(setting(settings, "llm_timeout_s")),
        max_concurrency=concurrency,
        retries=int(setting(settings, "llm_retries")),
        backoff_s=float(setting(settings, "llm_backoff_s")),
    )
    if not model:
        models = client.models()
        if not models:
            client.close()
            raise ValueError(f"{base_url} serves no model; set EXEMPLAR_LLM_MODEL")
        model = models[0]
        log.info("EXEMPLAR_LLM_MODEL not set: using %s, the first model %s serves", model, base_url)
    extra = setting(settings, "llm_extra_body")
    if isinstance(extra, str):
        extra = json.loads(extra) if extra.strip() else {}
    return LLM(
        client,
        model=model,
        store=store,
        dialect=dialect or "openai",
        api=str(setting(settings, "llm_api") or "completions"),
        extra_body=extra,
        cache=bool(setting(settings, "llm_cache")),
        cut_loops=bool(setting(settings, "llm_cut_loops")),
        on_close=on_close,
    )


@contextmanager
def open_llm(settings: Settings | None = None, *, store: LLMStore | None = None, session_factory: Any = None) -> Iterator[Any]:
    """`with open_llm() as llm:` for workers, the CLI and benchmarks."""
    llm = build_llm(settings, store=store, session_factory=session_factory)
    try:
        yield llm
    finally:
        llm.close()


class LLMProvider:
    """Builds the configured `LLM` once, on first `get()` (or at once with `start()`), and
    closes it with `close()`. Each process has one, in its `app.services.Services`, so that a
    process starts the embedded model only if something needs the LLM, and only once.
    `LLMProvider.of(llm)` hands out an LLM built elsewhere (its owner closes it).

        provider = LLMProvider(get_settings(), session_factory=sessions)
        provider.get().complete("1 + 1 =", role="probe", max_tokens=2).text
    """

    def __init__(self, settings: Settings | None = None, *, store: LLMStore | None = None, session_factory: Any = None):
        self._settings = settings
        self._store = store
        self._session_factory = session_factory
        self._llm: Any = None  # an `LLM`, or the `LanguageModel` given to `of()` (duck-typed: readiness reads its `client`)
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
            client = getattr(self._llm, "client", None)
            return str(getattr(client, "base_url", "") or "external")
        configured = str(getattr(self._settings, "llm_base_url", "") or "").strip()
        return configured or "embedded"

    @property
    def started(self) -> bool:
        return self._llm is not None

    def get(self):
        if self._llm is None:
            with self._lock:
                if self._llm is None:
                    try:
                        self._llm = build_llm(self._settings, store=self._store, session_factory=self._session_factory)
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
            models = self._llm.client.models(timeout_s=3.0)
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
