"""/v1/pools: create, list, get, delete; import and export."""

from __future__ import annotations

import asyncio
import threading
from typing import Annotated, Literal

from fastapi import APIRouter, Query, Request, Response, status
from fastapi.encoders import jsonable_encoder
from fastapi.responses import JSONResponse, StreamingResponse
from starlette.concurrency import run_in_threadpool

from app.api.bodies import BoundedJSONRoute
from app.api.deps import (
    EmbedderDep,
    QueueDep,
    ServicesDep,
    SessionDep,
    SettingsDep,
    commit_answer,
)
from app.api.errors import error_responses
from app.api.params import PoolName
from app.domains.checks import AnswerChecker
from app.examples import store
from app.examples.importers import FORMATS
from app.examples.reembed import submit_reembed
from app.examples.schemas import ImportOut, PoolIn, PoolList, PoolOut
from app.jobs.operations import get_job
from app.jobs.schemas import JobOut

router = APIRouter(prefix="/v1/pools", tags=["pools"], route_class=BoundedJSONRoute)

ImportFormat = Literal["auto", "jsonl", "json", "cap"]
assert ImportFormat.__args__ == FORMATS  # type: ignore[attr-defined]


@router.post("", status_code=status.HTTP_201_CREATED, response_model=PoolOut,
             responses=error_responses(409, s409="a pool of that name exists"))
def create_pool(spec: PoolIn, session: SessionDep) -> Response:
    pool = store.create_pool(session, spec)
    return commit_answer(session, store.pool_out(session, pool),
                         status_code=status.HTTP_201_CREATED)


@router.get("", response_model=PoolList)
def list_pools(session: SessionDep) -> PoolList:
    return PoolList(items=store.list_pools(session))


@router.get("/{name}", response_model=PoolOut, responses=error_responses(404))
def get_pool(name: PoolName, session: SessionDep) -> PoolOut:
    return store.pool_out(session, store.get_pool(session, name))


@router.delete("/{name}", status_code=status.HTTP_204_NO_CONTENT, responses=error_responses(404))
def delete_pool(name: PoolName, session: SessionDep) -> Response:
    store.delete_pool(session, name)
    session.commit()
    return Response(status_code=status.HTTP_204_NO_CONTENT)


@router.post(
    "/{name}/import",
    name="import_examples",
    response_model=ImportOut,
    responses=error_responses(404, 503),
    openapi_extra={"requestBody": {"required": True, "content": {
        "text/plain": {"schema": {"type": "string"}},
        "application/x-ndjson": {"schema": {"type": "string"}},
        # the file as bytes: what generated clients (openapi-python-client) send as a File
        "application/octet-stream": {"schema": {"type": "string", "format": "binary"}},
    }}},
    summary="Import a file (JSONL, JSON list, PoT prompt records or a CaP prompt) into a pool",
)
async def import_file(
    name: PoolName,
    request: Request,
    session: SessionDep,
    embedder: EmbedderDep,
    settings: SettingsDep,
    services: ServicesDep,
    format: Annotated[ImportFormat, Query(description="the file's format; auto tells JSONL, "
                                          "a JSON list and a CaP prompt apart")] = "auto",
    dry_run: Annotated[bool, Query(description="Check and report only: nothing is stored")] = False,
) -> ImportOut:
    """Every record's answer is checked against the pool's domain first (math: the program runs
    in the sandbox and sets `ans`; tabletop: it parses; python: the pool's answer_check). Those
    that fail are listed in `rejected` with their line and reason, and not stored.
    `dry_run=true` reports the same and stores nothing. At most EXEMPLAR_MAX_IMPORT_BYTES and
    EXEMPLAR_MAX_IMPORT_RECORDS (413). The file is validated whole, then written in batches,
    each its own transaction: an import that stops (after EXEMPLAR_IMPORT_TIMEOUT_S: 413, or
    when the client goes away) keeps the batches written, and the same file sent again reports
    them as duplicates."""
    text = store.decode_import(await request.body(), settings.limits.max_import_bytes)
    pool = store.get_pool(session, name)
    gone = threading.Event()
    watcher = asyncio.create_task(_watch_disconnect(request, gone))
    try:
        result = await run_in_threadpool(
            store.import_text, session, pool, text, format, embedder,
            settings.limits.max_batch_examples, checker=AnswerChecker(services), dry_run=dry_run,
            max_records=settings.limits.max_import_records, timeout_s=settings.limits.import_timeout_s,
            batch_examples=settings.limits.import_batch_examples, stopped=gone.is_set)
    finally:
        watcher.cancel()
    if dry_run:
        return ImportOut(**result.__dict__)
    return commit_answer(session, ImportOut(**result.__dict__))


async def _watch_disconnect(request: Request, gone: threading.Event) -> None:
    """Once the body is read, the next message from the server is the client's disconnect."""
    while True:
        message = await request.receive()
        if message["type"] == "http.disconnect":
            gone.set()
            return


@router.get("/{name}/export", response_class=StreamingResponse,
            responses={200: {"content": {"application/x-ndjson": {"schema": {"type": "string"}}}},
                       **error_responses(404)},
            summary="Export a pool as JSONL (import reads it back)")
def export_pool(name: PoolName, session: SessionDep, services: ServicesDep) -> StreamingResponse:
    return StreamingResponse(store.export_lines(session, services.sessions, name),
                             media_type="application/x-ndjson",
                             headers={"Content-Disposition": f'attachment; filename="{name}.jsonl"'})


@router.post("/{name}/reembed", status_code=202, response_model=JobOut, name="reembed_pool",
             summary="Rebuild a pool's vectors with this service's encoder (a job)",
             responses=error_responses(404, s404="no such pool"))
async def reembed(name: PoolName, session: SessionDep, settings: SettingsDep,
                  queue: QueueDep) -> JSONResponse:
    """Queues a job (kind `reembed`) that recomputes every example's question, answer and
    concepts vectors with the workers' encoder, then in one transaction writes them and records
    the encoder's model and dimension on the pool: selections see the old vectors or the new
    ones, never a mix. Poll GET /v1/jobs/{id} (progress `done` / `total`)."""
    job_id = await run_in_threadpool(submit_reembed, session, queue, name,
                                     max_attempts=settings.jobs.max_attempts)
    job = await run_in_threadpool(get_job, queue, job_id)
    return JSONResponse(jsonable_encoder(job), status_code=202,
                        headers={"Location": f"/v1/jobs/{job_id}"})
