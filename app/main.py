"""The application factory: ``uvicorn --factory app.main:create_app``."""

from __future__ import annotations

import logging
import threading
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi.routing import APIRoute
from fastapi_offline import FastAPIOffline

from app import __version__, telemetry
from app.api import augment as augment_api
from app.api import examples, health, pools
from app.api import execute as execute_api
from app.api import jobs as jobs_api
from app.api import keys as keys_api
from app.api import llm as llm_api
from app.api import metrics as metrics_api
from app.api import review as review_api
from app.api import select as select_api
from app.api import solve as solve_api
from app.api.auth import ADMIN, AUTH, AUTH_RESPONSES
from app.api.body_limit import BodyLimitMiddleware, BodyLimits
from app.api.contract import install_contract
from app.api.errors import install_error_handlers
from app.api.middleware import RequestContextMiddleware
from app.config import Settings
from app.services import Services, build_services
from app.ui import install_ui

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

        await run_in_threadpool(_warm_up, services)
        if settings.llm.start == "eager":
            # On the loop's own thread, not the pool's: the embedded server's child process is
            # tied to the thread that starts it (it dies with it). Nothing is served yet.
            services.llm.start()
        if settings.sandbox.prestart:
            threading.Thread(target=_start_quietly, args=(services.math_sandbox,),
                             name="sandbox-prestart", daemon=True).start()
        try:
            yield
        finally:
            if owned:
                await run_in_threadpool(services.close)
                await run_in_threadpool(telemetry.shutdown)

    # /docs and /redoc with Swagger UI's and ReDoc's assets served by the app (no CDN).
    # No default_response_class: for routes with a response model FastAPI writes JSON bytes
    # with pydantic-core directly; ORJSONResponse turns that off and measured slower (bench/load.py).
    app = FastAPIOffline(
        title="exemplar",
        version=__version__,
        description="Stores few-shot code examples with precomputed embeddings, augments them "
        "with an LLM, selects the few that fit each question, and executes the code an LLM "
        "returns in a sandbox or a simulated tabletop.",
        lifespan=lifespan,
        generate_unique_id_function=operation_id,
    )
    app.state.services = services
    # Traces when OTEL_EXPORTER_OTLP_ENDPOINT is set (app/telemetry.py); nothing otherwise.
    tracing = telemetry.setup("exemplar-api")
    if tracing is not None:
        tracing.instrument_app(app)
        tracing.instrument_engine(services.engine)

    app.add_middleware(BodyLimitMiddleware, limits=BodyLimits.of(settings))
    # Outermost: every answer gets its X-Request-ID and is timed.
    app.add_middleware(RequestContextMiddleware)
    install_error_handlers(app)
    install_contract(app)
    # Open: health, readiness and metrics (docs and the schema are the app's own routes).
    for router in (health.router, metrics_api.router):
        app.include_router(router)
    # Behind an API key when auth is on (app/api/auth.py).
    for router in (pools.router, examples.router, execute_api.router, jobs_api.router,
                   augment_api.router, llm_api.router, select_api.router, solve_api.router,
                   review_api.router):
        app.include_router(router, dependencies=AUTH, responses=AUTH_RESPONSES)
    app.include_router(keys_api.router, dependencies=ADMIN, responses=AUTH_RESPONSES)
    # The console at /ui (its pages check keys themselves: read to browse, write to change).
    install_ui(app)
    return app


def operation_id(route: APIRoute) -> str:
    """An operation's id in openapi.yaml is its route's name (the function's, or `name=`):
    `create_pool`, `select_examples`, ..., the method names of a generated client.
    tests/integration/api/test_contract.py holds them unique."""
    return route.name


def _warm_up(services: Services) -> None:
    """Before the first request is accepted: load the encoder and run it once (its first call
    costs a few hundred ms more than the next), and open a pooled database connection."""
    from sqlalchemy import text

    services.embedder.encode(["warm-up"])
    try:
        with services.engine.connect() as conn:
            conn.execute(text("SELECT 1"))
    except Exception:  # noqa: BLE001 - not up yet: /readyz says so, requests connect later
        log.warning("the database did not answer at start")


def _start_quietly(pool) -> None:
    try:
        pool.start()
    except Exception:  # noqa: BLE001 - the first request reports the failure
        log.warning("the sandbox did not start; the first request will say why")
