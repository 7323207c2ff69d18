"""The application factory: ``uvicorn --factory app.main:create_app``."""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi_offline import FastAPIOffline

from app import __version__
from app.api import examples, health, pools
from app.api import execute as execute_api
from app.api import jobs as jobs_api
from app.api import augment as augment_api
from app.api import llm as llm_api
from app.api import select as select_api
from app.api.body_limit import BodyLimitMiddleware
from app.api.contract import install_contract
from app.api.errors import install_error_handlers
from app.config import Settings, get_settings
from app.embeddings import get_embedder
from app.llm import LLMProvider
from app.sandbox import service as sandbox_service
from app.store.db import make_engine, make_sessionmaker

log = logging.getLogger("exemplar")


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        from starlette.concurrency import run_in_threadpool

        app.state.embedder = await run_in_threadpool(
            get_embedder, settings.embedding_model, batch_size=settings.embedding_batch_size,
            device=settings.embedding_device)
        if settings.llm_start == "eager":
            # On the loop's own thread, not the pool's: the embedded server's child process is
            # tied to the thread that starts it (it dies with it). Nothing is served yet.
            app.state.llm_provider.start()
        try:
            yield
        finally:
            await run_in_threadpool(app.state.llm_provider.close)
            app.state.engine.dispose()
            app.state.sandbox_pool.close()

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
    )
    app.state.settings = settings
    app.state.engine = make_engine(settings.database_url, echo=settings.database_echo)
    app.state.sessionmaker = make_sessionmaker(app.state.engine)
    app.state.embedder = None
    # Components add {"name": callable -> {"ok": bool, ...}} here; /readyz reports each.
    app.state.readiness_probes = {}
    app.state.llm_provider = LLMProvider(settings, session_factory=app.state.sessionmaker)
    app.state.readiness_probes["llm"] = app.state.llm_provider.readiness
    sandbox_service.install(app, settings)

    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_import_bytes)
    install_error_handlers(app)
    install_contract(app)
    app.include_router(health.router)
    app.include_router(pools.router)
    app.include_router(examples.router)
    app.include_router(execute_api.router)
    app.include_router(jobs_api.router)
    app.include_router(augment_api.router)
    app.include_router(llm_api.router)
    app.include_router(select_api.router)
    return app
