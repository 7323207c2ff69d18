"""POST /v1/select: Scheme 1 (or a baseline strategy) over one pool, for one question."""

from __future__ import annotations

from fastapi import APIRouter, Request
from starlette.concurrency import run_in_threadpool

from app.api.deps import EmbedderDep
from app.api.errors import error_responses
from app.selection.schemas import SelectIn, SelectOut
from app.selection.service import SelectionService

router = APIRouter(prefix="/v1", tags=["select"])


def selection_service(request: Request, embedder) -> SelectionService:
    """The app's shared service (one pool-matrix and feature cache per process)."""
    state = request.app.state
    service = getattr(state, "selection_service", None)
    if service is None or service.embedder is not embedder:
        from app.selection import build_service

        service = build_service(state, embedder)
        state.selection_service = service
    return service


@router.post("/select", response_model=SelectOut, responses=error_responses(404, 503),
             summary="Select the few-shot examples for a question")
async def select_examples(body: SelectIn, request: Request, embedder: EmbedderDep) -> SelectOut:
    service = selection_service(request, embedder)
    result = await run_in_threadpool(
        service.select, body.pool, body.question, passage=body.passage, overrides=body.overrides(),
        strategy=body.strategy, order=body.order)
    from app.selection import result_out

    return result_out(result)
