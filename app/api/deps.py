"""FastAPI dependencies: the request's database session and the shared embedder."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Request
from sqlalchemy.orm import Session

from app.config import Settings
from app.embeddings import Embedder
from app.errors import Unavailable


def get_session(request: Request) -> Iterator[Session]:
    """A session per request. Routers commit explicitly before they answer, so a client never
    sees success for a write that did not land; anything uncommitted is rolled back."""
    session = request.app.state.sessionmaker()
    try:
        yield session
    finally:
        session.rollback()
        session.close()


def get_embedder(request: Request) -> Embedder:
    embedder = getattr(request.app.state, "embedder", None)
    if embedder is None:
        raise Unavailable("the embedding model is still loading; retry in a few seconds")
    return embedder


def get_app_settings(request: Request) -> Settings:
    return request.app.state.settings


SessionDep = Annotated[Session, Depends(get_session)]
EmbedderDep = Annotated[Embedder, Depends(get_embedder)]
SettingsDep = Annotated[Settings, Depends(get_app_settings)]
