"""Building the configured `LLM` from settings, in the app or outside it."""

from __future__ import annotations

import json
import logging
from contextlib import contextmanager
from collections.abc import Iterator
from typing import Any

from app.llm.client import OpenAICompatClient
from app.llm.embedded import EmbeddedServer
from app.llm.store import LLMStore, MemoryLLMStore

log = logging.getLogger(__name__)

# Defaults for settings the app's Settings class may not define (one place: app/config.py wins).
DEFAULTS: dict[str, Any] = {
    "llm_base_url": "",
    "llm_model": "",
    "llm_api_key": "",
    "llm_api": "completions",
    "llm_dialect": "",
    "llm_timeout_s": 120.0,
    "llm_max_concurrency": 4,
    "llm_retries": 2,
    "llm_backoff_s": 0.5,
    "llm_extra_body": {},
    "llm_cache": True,
    "llm_embedded_model_path": "",
    "llm_embedded_threads": 2,
    "llm_embedded_ctx": 4096,
    "llm_embedded_startup_timeout_s": 120.0,
}


def setting(settings: Any, name: str) -> Any:
    value = getattr(settings, name, DEFAULTS[name])
    if hasattr(value, "get_secret_value"):
        value = value.get_secret_value()
    return value


def build_llm(settings: Any = None, *, store: LLMStore | None = None, session_factory: Any = None):
    """The `LLM` the settings describe. With no `llm_base_url`, starts the embedded model
    (blocking until it answers) and stops it again on `llm.close()`."""
    from app.llm.service import LLM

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
        )
        base_url = server.start()
        on_close.append(server.stop)
        model = server.model
        dialect = "llama_cpp"
        concurrency = 1  # one llama.cpp context: extra requests would only queue inside the server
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
        on_close=on_close,
    )


@contextmanager
def open_llm(settings: Any = None, *, store: LLMStore | None = None, session_factory: Any = None) -> Iterator[Any]:
    """`with open_llm() as llm:` for workers, the CLI and benchmarks."""
    llm = build_llm(settings, store=store, session_factory=session_factory)
    try:
        yield llm
    finally:
        llm.close()
