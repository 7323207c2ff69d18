"""FastAPI dependencies: the parts of the app's `Services` (app.services) a route needs."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Request, Response
from pydantic import BaseModel
from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import Session

from app.config import Settings
from app.errors import Unavailable
from app.jobs.queue import JobQueue
from app.protocols import Encoder, LanguageModel
from app.selection.selector import SelectionService
from app.services import Services


def get_services(request: Request) -> Services:
    services: Services = request.app.state.services
    return services


ServicesDep = Annotated[Services, Depends(get_services)]


def get_session(services: ServicesDep) -> Iterator[Session]:
    """A session per request. Routers commit explicitly before they answer, so a client never
    sees success for a write that did not land; anything uncommitted is rolled back."""
    session = services.sessions()
    try:
        yield session
    finally:
        try:
            session.rollback()
            session.close()
        except OperationalError:
            # The database went away after the answer was sent (a restart): the answer stands,
            # and the pool drops the dead connection.
            session.invalidate()


def commit_answer(session: Session, out: BaseModel, *, status_code: int = 200,
                  headers: dict[str, str] | None = None) -> Response:
    """Write `out` as the JSON answer, then commit: an answer that cannot be written (a 500)
    leaves no row behind, since the session's transaction is rolled back instead."""
    content = out.model_dump_json().encode()
    session.commit()
    return Response(content, status_code=status_code, media_type="application/json",
                    headers=headers)


def get_embedder(services: ServicesDep) -> Encoder:
    embedder: Encoder | None = services.loaded("embedder")
    if embedder is None:
        raise Unavailable("the embedding model is still loading; retry in a few seconds")
    return embedder


def get_app_settings(services: ServicesDep) -> Settings:
    return services.settings


def get_queue(services: ServicesDep) -> JobQueue:
    return services.queue


def get_llm(services: ServicesDep) -> LanguageModel:
    """The process's LLM (started on first use; LLMError -> its HTTP status)."""
    return services.llm.get()


def get_selection(services: ServicesDep, embedder: Annotated[Encoder, Depends(get_embedder)]) -> SelectionService:
    """The selection service, once the encoder it needs has loaded (503 before)."""
    return services.selection


SessionDep = Annotated[Session, Depends(get_session)]
EmbedderDep = Annotated[Encoder, Depends(get_embedder)]
SettingsDep = Annotated[Settings, Depends(get_app_settings)]
QueueDep = Annotated[JobQueue, Depends(get_queue)]
LLMDep = Annotated[LanguageModel, Depends(get_llm)]
SelectionDep = Annotated[SelectionService, Depends(get_selection)]
