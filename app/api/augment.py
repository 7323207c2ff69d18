"""POST /v1/augment: augment a pool's examples, as a job (kind ``augment``)."""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.encoders import jsonable_encoder
from fastapi.responses import JSONResponse
from starlette.concurrency import run_in_threadpool

from app.api.bodies import BoundedJSONRoute
from app.api.deps import QueueDep, SessionDep, SettingsDep
from app.api.errors import error_responses
from app.augmentation import AUGMENT_KIND
from app.augmentation.run import check_limits, load_seeds
from app.augmentation.schemas import AugmentIn
from app.errors import InvalidInput
from app.jobs.operations import get_job
from app.jobs.schemas import JobOut

router = APIRouter(prefix="/v1", tags=["augment"], route_class=BoundedJSONRoute)


@router.post("/augment", status_code=202, response_model=JobOut, name="augment_pool",
             summary="Augment a pool's examples with the LLM (a job)",
             responses=error_responses(404, 422, s404="no such pool",
                                       s422="bad stages, iterations, retries or example_ids"))
async def augment(body: AugmentIn, session: SessionDep, settings: SettingsDep,
                  queue: QueueDep) -> JSONResponse:
    """Queues a job that runs the paper's three stages over the pool's seed examples (or
    `example_ids`): stage 1 rephrases the question and infers its answer, stage 2 answers the
    refined question from other examples, stage 3 extends the answer program by one step and
    writes its question, `iterations` times. Each candidate must pass consistency checking
    (same executed output, similar steps) to be stored, with origin `augmented`, its parent,
    stage and iteration. Poll GET /v1/jobs/{id}: progress has examples_done / examples_total,
    accepted and rejected; the result lists the accepted examples and every rejection with the
    check that failed. Cancel with POST /v1/jobs/{id}/cancel. Running it again stores nothing
    twice."""
    check_limits(body, settings)
    # Fail now, with a 4xx, on an unknown pool or foreign example ids (not later in the job).
    _, seeds, _ = await run_in_threadpool(load_seeds, session, body)
    if not seeds:
        raise InvalidInput(f"pool {body.pool!r} has no seed examples to augment; add some or "
                           "pass example_ids", field="pool")
    job_id = await run_in_threadpool(queue.enqueue, AUGMENT_KIND, body.model_dump(),
                                     max_attempts=settings.jobs.max_attempts)
    job = await run_in_threadpool(get_job, queue, job_id)
    return JSONResponse(jsonable_encoder(job), status_code=202,
                        headers={"Location": f"/v1/jobs/{job_id}"})
