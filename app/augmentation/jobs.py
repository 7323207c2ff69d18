"""Job kind ``augment``: payload = the body of POST /v1/augment; result = `augment_pool`'s report.

Progress: ``{examples_done, examples_total, accepted, rejected, skipped, llm_calls}`` after every
seed. Cancellation is checked before every LLM call and every program run. A retried attempt
reruns from the start; cached LLM calls and content de-duplication make that cheap and free of
duplicates. The LLM, sandbox pools and embedder are the worker's (`ctx.services`).
"""

from __future__ import annotations

from typing import Any

from app.jobs.registry import JobContext, RetryableJobError


def build_executor(domain: str, services: Any, tag: str | None = None) -> Any:
    """The executor that checks a candidate's program: the math sandbox, or the tabletop."""
    from app.augmentation.adapters import SandboxExecutor, TabletopExecutor

    if domain == "math":
        return SandboxExecutor(services.math_pool)
    settings = services.settings
    return TabletopExecutor(services.tabletop_pool, services.llm.get,
                            timeout_s=settings.tabletop_timeout_s,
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
    from app.examples.service import get_pool
    from app.llm.errors import LLMTimeout, LLMUnavailable
    from app.sandbox import SandboxUnavailable

    services = ctx.services
    settings = services.settings
    ctx.raise_if_cancelled()
    request = request_from_payload(ctx.payload, settings)
    with services.sessions() as session:
        domain = get_pool(session, request.pool).domain
    tag = f"job:{ctx.job_id}"
    try:
        generator = LLMGenerator(services.llm.get(), temperature=settings.augment_temperature,
                                 seed=settings.augment_seed, tag=tag)
        executor = build_executor(domain, services, tag)
        return augment_pool(services.sessions, request, generator=generator, executor=executor,
                            embedder=services.embedder, progress=ctx.report_progress,
                            checkpoint=ctx.raise_if_cancelled)
    except (LLMUnavailable, LLMTimeout, SandboxUnavailable) as exc:
        raise RetryableJobError(f"{type(exc).__name__}: {exc}") from exc
