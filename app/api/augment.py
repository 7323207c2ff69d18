"""POST /v1/augment: augment a pool's examples, as a job (kind ``augment``)."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.encoders import jsonable_encoder
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from app.api.deps import SessionDep, SettingsDep
from app.api.errors import error_responses
from app.api.jobs import get_job_queue
from app.augmentation import AUGMENT_KIND
from app.augmentation.schemas import AugmentIn
from app.augmentation.service import AugmentRequest, load_seeds
from app.errors import InvalidInput
from app.jobs.schemas import JobOut
from app.jobs.service import get_job

router = APIRouter(prefix="/v1", tags=["augment"])


@router.post("/augment", status_code=202, response_model=JobOut,
             summary="Augment a pool's examples with the LLM (a job)",
             responses=error_responses(404, 422, s404="no such pool",
                                       s422="bad stages, iterations, retries or example_ids"))
async def augment(body: AugmentIn, request: Request, session: SessionDep,
                  settings: SettingsDep) -> JSONResponse:
    """Queues a job that runs the paper's three stages over the pool's seed examples (or
    `example_ids`): stage 1 rephrases the question and infers its answer, stage 2 answers the
    refined question from other examples, stage 3 extends the answer program by one step and
    writes its question, `iterations` times. Each candidate must pass consistency checking
    (same executed output, similar steps) to be stored, with origin `augmented`, its parent,
    stage and iteration. Poll GET /v1/jobs/{id}: progress has examples_done / examples_total,
    accepted and rejected; the result lists the accepted examples and every rejection with the
    check that failed. Cancel with POST /v1/jobs/{id}/cancel. Running it again stores nothing
    twice."""
    if body.iterations > settings.augment_max_iterations:
        raise InvalidInput(f"iterations: at most {settings.augment_max_iterations} "
                           "(EXEMPLAR_AUGMENT_MAX_ITERATIONS)", field="iterations")
    if body.retries > settings.augment_max_retries:
        raise InvalidInput(f"retries: at most {settings.augment_max_retries} "
                           "(EXEMPLAR_AUGMENT_MAX_RETRIES)", field="retries")
    # Fail now, with a 4xx, on an unknown pool or foreign example ids (not later in the job).
    _, seeds, _ = await run_in_threadpool(
        load_seeds, session, AugmentRequest(pool=body.pool, example_ids=body.example_ids))
    if not seeds:
        raise InvalidInput(f"pool {body.pool!r} has no seed examples to augment; add some or "
                           "pass example_ids", field="pool")
    queue = get_job_queue(request)
    job_id = await run_in_threadpool(queue.enqueue, AUGMENT_KIND, body.model_dump(),
                                     max_attempts=settings.job_max_attempts)
    job = await run_in_threadpool(get_job, queue, job_id)
    return JSONResponse(jsonable_encoder(job), status_code=202,
                        headers={"Location": f"/v1/jobs/{job_id}"})
