"""Job kind ``augment``: payload = the body of POST /v1/augment (`AugmentIn`); result =
`augment_pool`'s `AugmentResult`.

Progress: ``{examples_done, examples_total, accepted, rejected, skipped, llm_calls}`` after every
seed. Cancellation is checked before every LLM call and every program run. A retried attempt
reruns from the start; cached LLM calls and content de-duplication make that cheap and free of
duplicates. The LLM, sandbox pools and embedder are the worker's (`ctx.services`).
"""

from __future__ import annotations

from typing import Any

from app.jobs.registry import JobContext, RetryableJobError


def run_augment_job(ctx: JobContext) -> dict[str, Any]:
    from app.augmentation.run import run_augment
    from app.augmentation.schemas import AugmentIn
    from app.llm.errors import LLMTimeout, LLMUnavailable
    from app.sandbox import SandboxUnavailable

    ctx.raise_if_cancelled()
    request = AugmentIn.model_validate(ctx.payload)
    try:
        result = run_augment(ctx.services, request, tag=f"job:{ctx.job_id}",
                             progress=ctx.report_progress, checkpoint=ctx.raise_if_cancelled)
    except (LLMUnavailable, LLMTimeout, SandboxUnavailable) as exc:
        raise RetryableJobError(f"{type(exc).__name__}: {exc}") from exc
    return result.as_json()
