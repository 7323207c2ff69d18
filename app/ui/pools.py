"""Console pages of pools: the list (counts by origin), create, a pool's examples (searchable),
one example with its augmentation lineage, import and export."""

from __future__ import annotations

from typing import Annotated
from urllib.parse import urlencode

from fastapi import APIRouter, Depends, File, Form, Query, Request, UploadFile
from fastapi.responses import StreamingResponse
from starlette.concurrency import run_in_threadpool

from app.api.deps import EmbedderDep, ServicesDep, SessionDep, SettingsDep
from app.domains.checks import AnswerChecker
from app.errors import InvalidInput
from app.examples import store
from app.examples.importers import FORMATS
from app.examples.schemas import PoolIn
from app.ui import pool_views
from app.ui.access import ui_read, ui_write
from app.ui.rendering import UIRoute, is_htmx, parse_form, redirect, render

router = APIRouter(prefix="/ui/pools", route_class=UIRoute, include_in_schema=False)
PAGE = 50


@router.get("", dependencies=[Depends(ui_read)])
def pools_page(request: Request, session: SessionDep,
               deleted: Annotated[str, Query(max_length=100)] = ""):
    return render(request, "pools.html", pools=store.list_pools(session),
                  origins=store.origin_counts(session), deleted=deleted)


@router.post("", dependencies=[Depends(ui_write)])
def create_pool(request: Request, session: SessionDep, name: Annotated[str, Form()],
                domain: Annotated[str, Form()], description: Annotated[str, Form()] = ""):
    spec = parse_form(request, PoolIn, {"name": name.strip(), "domain": domain,
                               "description": description.strip() or None})
    store.create_pool(session, spec)
    session.commit()
    return redirect(request, f"/ui/pools/{spec.name}")


@router.post("/{name}/delete", dependencies=[Depends(ui_write)])
def delete_pool(request: Request, name: str, session: SessionDep,
                confirm: Annotated[str, Form(max_length=200)] = ""):
    """Delete a pool and its examples, once the form's confirmation names it."""
    pool = store.get_pool(session, name)
    if confirm.strip() != pool.name:
        raise InvalidInput(f"to delete pool {pool.name!r} and its examples, type its name "
                           f"{pool.name!r} in the confirmation box", field="confirm")
    store.delete_pool(session, pool.name)
    session.commit()
    return redirect(request, "/ui/pools?" + urlencode({"deleted": pool.name}))


@router.get("/{name}", dependencies=[Depends(ui_read)])
def pool_page(request: Request, name: str, session: SessionDep, settings: SettingsDep,
              q: Annotated[str, Query(max_length=1000)] = "",
              origin: Annotated[str, Query(pattern="^(|seed|augmented)$")] = "",
              sort: pool_views.SortKey = "id",
              page: Annotated[int, Query(ge=1, le=1_000_000)] = 1):
    pool = store.get_pool(session, name)
    found = pool_views.examples_page(session, pool, q=q, origin=origin, sort=sort, page=page,
                                     per_page=PAGE)

    def page_url(number: int) -> str:
        return f"/ui/pools/{name}?" + urlencode({"q": q, "origin": origin, "sort": sort,
                                                  "page": number})

    context = dict(pool=store.pool_out(session, pool), examples=found.rows, found=found, q=q,
                   origin=origin, sort=sort, sorts=pool_views.SORTS,
                   prev_url=page_url(found.page - 1) if found.page > 1 else None,
                   next_url=page_url(found.page + 1) if found.page < found.pages else None,
                   imported=request.query_params.get("imported"))
    if is_htmx(request) and request.headers.get("HX-Target") == "examples":
        return render(request, "_examples.html", **context)
    return render(request, "pool.html", formats=FORMATS,
                  counts=store.origin_counts(session).get(pool.name, {}), **context)


@router.get("/{name}/examples/{example_id}", dependencies=[Depends(ui_read)])
def example_page(request: Request, name: str, example_id: int, session: SessionDep):
    pool = store.get_pool(session, name)
    example = store.get_example(session, pool, example_id)
    return render(request, "example.html", pool=pool, example=example,
                  root=store.lineage(session, pool, example))


@router.post("/{name}/import", dependencies=[Depends(ui_write)])
async def import_file(request: Request, name: str, session: SessionDep, embedder: EmbedderDep,
                      settings: SettingsDep, services: ServicesDep, file: Annotated[UploadFile, File()],
                      format: Annotated[str, Form()] = "auto"):
    text = store.decode_import(await file.read(settings.limits.max_import_bytes + 1),
                                 settings.limits.max_import_bytes)
    pool = store.get_pool(session, name)
    result = await run_in_threadpool(store.import_text, session, pool, text, format, embedder,
                                     settings.limits.max_batch_examples, checker=AnswerChecker(services))
    session.commit()
    summary = (f"{file.filename}: {result.records} records ({result.format}), {result.created} "
               f"added, {result.duplicates} duplicates" + (", prompt header set" if result.header_set else "")
               + "".join(f"; {r['where']} not stored: {r['reason']}" for r in result.rejected[:5])
               + (f"; {len(result.rejected) - 5} more not stored" if len(result.rejected) > 5 else ""))
    return redirect(request, f"/ui/pools/{name}?" + urlencode({"imported": summary}))


@router.get("/{name}/export", dependencies=[Depends(ui_read)])
def export_pool(name: str, session: SessionDep, services: ServicesDep) -> StreamingResponse:
    """The API's export (GET /v1/pools/{name}/export), reachable with the console's cookie."""
    return StreamingResponse(store.export_lines(session, services.sessions, name),
                             media_type="application/x-ndjson",
                             headers={"Content-Disposition": f'attachment; filename="{name}.jsonl"'})
