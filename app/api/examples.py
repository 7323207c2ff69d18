"""/v1/pools/{name}/examples: add a batch, list with filters and cursor, get, delete."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request, Response, status

from app.actors import actor_of
from app.api.bodies import BoundedJSONRoute
from app.api.deps import EmbedderDep, ServicesDep, SessionDep, SettingsDep, commit_answer
from app.api.errors import error_responses
from app.api.params import ExampleId, PoolName
from app.domains.checks import AnswerChecker, check_python_batch
from app.examples import store
from app.examples.schemas import (
    AddExamplesOut,
    DuplicateOut,
    ExampleBatchIn,
    ExampleOut,
    ExamplePage,
    Origin,
    ReviewState,
)

router = APIRouter(prefix="/v1/pools/{name}/examples", tags=["examples"],
                   route_class=BoundedJSONRoute)


@router.post("", status_code=status.HTTP_201_CREATED, response_model=AddExamplesOut,
             responses=error_responses(404, 409, 503, s409="a concurrent request added some of "
                                       "these examples; retry"))
def add_examples(name: PoolName, batch: ExampleBatchIn, request: Request, session: SessionDep,
                 embedder: EmbedderDep, services: ServicesDep) -> Response:
    """In a python pool each example must pass the pool's answer_check (422 naming the first
    that does not); other domains store what they are given (imports are checked)."""
    pool = store.get_pool(session, name)
    check_python_batch(pool, batch.examples, AnswerChecker(services))
    result = store.add_examples(session, pool, batch.examples, embedder,
                                  actor=actor_of(request))
    return commit_answer(session, AddExamplesOut(
        created=[store.example_out(e, name) for e in result.created],
        duplicates=[DuplicateOut(index=i, existing_id=x) for i, x in result.duplicates],
    ), status_code=status.HTTP_201_CREATED)


@router.get("", response_model=ExamplePage, responses=error_responses(404))
def list_examples(
    name: PoolName,
    session: SessionDep,
    settings: SettingsDep,
    origin: Origin | None = None,
    q: Annotated[str | None, Query(max_length=1000, description="Only examples whose question "
                                   "contains this text (case-insensitive)")] = None,
    metadata: Annotated[list[str], Query(description="key:value, repeatable (all must match)")] = [],  # noqa: B006 - FastAPI copies a Query default
    cursor: str | None = None,
    limit: Annotated[int | None, Query(ge=1, le=500)] = None,
    include_embeddings: bool = False,
    review_state: ReviewState | None = None,
) -> ExamplePage:
    pool = store.get_pool(session, name)
    rows, next_cursor = store.list_examples(
        session, pool, origin=origin, metadata=store.parse_metadata_filters(metadata),
        cursor=cursor, limit=min(limit or settings.limits.page_size_default, settings.limits.page_size_max), q=q,
        review_state=review_state)
    return ExamplePage(items=[store.example_out(e, name, with_vectors=include_embeddings)
                              for e in rows], next_cursor=next_cursor)


@router.get("/{example_id}", response_model=ExampleOut, responses=error_responses(404))
def get_example(name: PoolName, example_id: ExampleId, session: SessionDep,
                include_embeddings: bool = False) -> ExampleOut:
    pool = store.get_pool(session, name)
    return store.example_out(store.get_example(session, pool, example_id), name,
                               with_vectors=include_embeddings)


@router.delete("/{example_id}", status_code=status.HTTP_204_NO_CONTENT,
               responses=error_responses(404))
def delete_example(name: PoolName, example_id: ExampleId, session: SessionDep) -> Response:
    pool = store.get_pool(session, name)
    store.delete_example(session, pool, example_id)
    session.commit()
    return Response(status_code=status.HTTP_204_NO_CONTENT)
