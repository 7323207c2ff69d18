"""POST /v1/select: Scheme 1 (or a baseline strategy) over one pool, for one question;
POST /v1/select:batch: the same for many questions in one request."""

from __future__ import annotations

from fastapi import APIRouter
from starlette.concurrency import run_in_threadpool

from app.api.bodies import BoundedJSONRoute
from app.api.deps import SelectionDep
from app.api.errors import error_responses
from app.selection.batch import SelectBatchIn, SelectBatchOut, select_batch
from app.selection.schemas import SelectIn, SelectOut

router = APIRouter(prefix="/v1", tags=["select"], route_class=BoundedJSONRoute)


@router.post("/select", response_model=SelectOut, responses=error_responses(404, 503),
             summary="Select the few-shot examples for a question")
async def select_examples(body: SelectIn, selection: SelectionDep) -> SelectOut:
    return await run_in_threadpool(
        selection.select, body.pool, body.question, passage=body.passage, overrides=body.overrides(),
        strategy=body.strategy, order=body.order)


@router.post("/select:batch", response_model=SelectBatchOut, responses=error_responses(404, 503),
             name="select_examples_batch",
             summary="Select the few-shot examples for many questions (one encoder call)")
async def select_examples_batch(body: SelectBatchIn, selection: SelectionDep) -> SelectBatchOut:
    """Each question gets what POST /v1/select would answer for it with the same pool, strategy
    and knobs; the pool is read once and every question's texts are embedded in one call."""
    return await run_in_threadpool(
        select_batch, selection, body.pool, body.questions, overrides=body.overrides(),
        strategy=body.strategy, order=body.order)
