"""The application factory: ``uvicorn --factory app.main:create_app``."""

from __future__ import annotations

import logging
import threading
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse

from app import __version__
from app.api import examples, health, pools
from app.api import execute as execute_api
from app.api import jobs as jobs_api
from app.api import augment as augment_api
from app.api import llm as llm_api
from app.api import select as select_api
from app.api import solve as solve_api
from app.api.errors import install_error_handlers
from app.config import Settings
from app.services import Services, build_services

log = logging.getLogger("exemplar")


def create_app(settings: Settings | None = None, *, services: Services | None = None) -> FastAPI:
    """The app over `services` (built from `settings` when not given, and then closed with the
    app; a caller's own services stay theirs to close)."""
    owned = services is None
    services = services or build_services(settings)
    settings = services.settings

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        from starlette.concurrency import run_in_threadpool

        await run_in_threadpool(lambda: services.embedder)
        if settings.llm_start == "eager":
            # On the loop's own thread, not the pool's: the embedded server's child process is
            # tied to the thread that starts it (it dies with it). Nothing is served yet.
            services.llm.start()
        if settings.sandbox_prestart:
            threading.Thread(target=_start_quietly, args=(services.math_pool,),
                             name="sandbox-prestart", daemon=True).start()
        try:
            yield
        finally:
            if owned:
                await run_in_threadpool(services.close)

    app = FastAPI(
        title="exemplar",
        version=__version__,
        description="Stores few-shot code examples with precomputed embeddings, augments them "
        "with an LLM, selects the few that fit each question, and executes the code an LLM "
        "returns in a sandbox or a simulated tabletop.",
        lifespan=lifespan,
    )
    app.state.services = services

    @app.middleware("http")
    async def limit_body_size(request: Request, call_next):
        length = request.headers.get("content-length")
        if length and length.isdigit() and int(length) > settings.max_import_bytes:
            return JSONResponse(
                {"detail": f"request body is {int(length):,} bytes; the limit is "
                           f"{settings.max_import_bytes:,} (EXEMPLAR_MAX_IMPORT_BYTES)"},
                status_code=413)
        return await call_next(request)

    install_error_handlers(app)
    for router in (health.router, pools.router, examples.router, execute_api.router,
                   jobs_api.router, augment_api.router, llm_api.router, select_api.router,
                   solve_api.router):
        app.include_router(router)
    return app


def _start_quietly(pool) -> None:
    try:
        pool.start()
    except Exception:  # noqa: BLE001 - the first request reports the failure
        log.warning("the sandbox did not start; the first request will say why")
