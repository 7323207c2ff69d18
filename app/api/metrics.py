"""GET /metrics: Prometheus text format (see app/metrics.py for the series)."""

from __future__ import annotations

from fastapi import APIRouter, Depends, Request, Response
from starlette.concurrency import run_in_threadpool

from app import metrics
from app.api.auth import authorize_metrics

router = APIRouter(tags=["health"])


@router.get("/metrics", response_class=Response, dependencies=[Depends(authorize_metrics)],
            responses={200: {"content": {"text/plain": {"schema": {"type": "string"}}},
                             "description": "Prometheus text exposition format 0.0.4"}})
async def get_metrics(request: Request) -> Response:
    """Request latency by route and status, LLM calls, tokens and cache hits by role, sandbox
    runs by outcome (this process), and jobs by kind and state with the oldest queued job's age
    (from the database). Open unless EXEMPLAR_METRICS_REQUIRE_KEY is set."""
    state = request.app.state
    registry = getattr(state, "jobs_metrics", None)
    if registry is None:
        registry = state.jobs_metrics = metrics.jobs_registry(state.services.engine)
    body = await run_in_threadpool(metrics.render, registry)
    return Response(body, media_type=metrics.CONTENT_TYPE)
