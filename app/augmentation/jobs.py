"""Job kind ``augment``: payload = the body of POST /v1/augment; result = `augment_pool`'s report.

Progress: ``{examples_done, examples_total, accepted, rejected, skipped, llm_calls}`` after every
seed. Cancellation is checked before every LLM call and every program run. A retried attempt
reruns from the start; cached LLM calls and content de-duplication make that cheap and free of
duplicates.
"""

from __future__ import annotations

import atexit
import threading
from typing import Any

from app.jobs.registry import JobContext, RetryableJobError

_lock = threading.Lock()
_resources: dict[str, Any] = {}


def _shared(name: str, make) -> Any:
    with _lock:
        if name not in _resources:
            _resources[name] = make()
        return _resources[name]


def _sessions(settings: Any) -> Any:
    from app.store.db import make_engine, make_sessionmaker

    return _shared(f"sessions:{settings.database_url}",
                   lambda: make_sessionmaker(make_engine(settings.database_url)))


def _llm(settings: Any) -> Any:
    from app.llm import LLMProvider

    def make():
        provider = LLMProvider(settings, session_factory=_sessions(settings))
        atexit.register(provider.close)
        return provider

    return _shared("llm", make).get()


def _math_pool(settings: Any) -> Any:
    from app.sandbox.service import make_pool

    def make():
        pool = make_pool(settings)
        atexit.register(pool.close)
        return pool

    return _shared("math_pool", make)


def build_executor(domain: str, settings: Any, llm: Any, tag: str | None = None) -> Any:
    from app.augmentation.adapters import SandboxExecutor, TabletopExecutor

    if domain == "math":
        return SandboxExecutor(_math_pool(settings))
    from app.jobs.handlers.tabletop import sandbox_pool

    return TabletopExecutor(sandbox_pool(), llm, timeout_s=settings.tabletop_timeout_s,
                            max_actions=settings.tabletop_max_actions, tag=tag)


def request_from_payload(payload: dict[str, Any], settings: Any) -> Any:
    from app.augmentation.service import AugmentRequest

    return AugmentRequest(
        pool=payload["pool"], example_ids=payload.get("example_ids"),
        stages=tuple(payload.get("stages") or (1, 2, 3)),
        iterations=int(payload.get("iterations") or 1),
        retries=int(payload.get("retries", 2)),
        threshold=float(settings.augment_similarity_threshold), seed=int(settings.augment_seed))


def run_augment_job(ctx: JobContext) -> dict[str, Any]:
    from app.augmentation.adapters import LLMGenerator
    from app.augmentation.service import augment_pool
    from app.config import get_settings
    from app.embeddings import get_embedder
    from app.examples.service import get_pool
    from app.llm.errors import LLMTimeout, LLMUnavailable
    from app.sandbox import SandboxUnavailable

    settings = get_settings()
    ctx.raise_if_cancelled()
    sessions = _sessions(settings)
    request = request_from_payload(ctx.payload, settings)
    with sessions() as session:
        domain = get_pool(session, request.pool).domain
    tag = f"job:{ctx.job_id}"
    try:
        llm = _llm(settings)
        generator = LLMGenerator(llm, temperature=settings.augment_temperature,
                                 seed=settings.augment_seed, tag=tag)
        executor = build_executor(domain, settings, llm, tag)
        embedder = get_embedder(settings.embedding_model,
                                batch_size=settings.embedding_batch_size)
        return augment_pool(sessions, request, generator=generator, executor=executor,
                            embedder=embedder, progress=ctx.report_progress,
                            checkpoint=ctx.raise_if_cancelled)
    except (LLMUnavailable, LLMTimeout, SandboxUnavailable) as exc:
        raise RetryableJobError(f"{type(exc).__name__}: {exc}") from exc
