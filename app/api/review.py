"""The review loop: edit an example, approve or reject many, a pool's approval option, and the
history of every change (app/examples/review.py)."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response
from starlette.concurrency import run_in_threadpool

from app.actors import actor_of
from app.api.bodies import BoundedJSONRoute
from app.api.deps import EmbedderDep, ServicesDep, SessionDep, commit_answer
from app.api.errors import error_responses
from app.api.params import ExampleId, PoolName
from app.domains.checks import AnswerChecker
from app.examples import review, store
from app.examples.review_schemas import (
    EventOut,
    EventPage,
    ExamplePatch,
    PoolPatch,
    ReviewChangeOut,
    ReviewIn,
    ReviewOut,
)
from app.examples.schemas import ExampleOut, PoolOut
from app.store.models import ExampleEvent

router = APIRouter(tags=["review"], route_class=BoundedJSONRoute)


def event_out(event: ExampleEvent) -> EventOut:
    return EventOut(id=event.id, example_id=event.example_id, actor=event.actor,
                    action=event.action, changes=event.changes or {}, reason=event.reason,
                    created_at=event.created_at)


@router.patch("/v1/pools/{name}", response_model=PoolOut, responses=error_responses(404),
              summary="Change a pool's options (require_approval, description)")
def update_pool(name: PoolName, patch: PoolPatch, session: SessionDep) -> Response:
    pool = review.update_pool(session, store.get_pool(session, name), patch)
    return commit_answer(session, store.pool_out(session, pool))


@router.patch("/v1/pools/{name}/examples/{example_id}", response_model=ExampleOut,
              responses=error_responses(404, 409, 503, s409="the edit makes it a copy of "
                                        "another example"),
              summary="Edit an example or set its review state")
async def update_example(name: PoolName, example_id: ExampleId, patch: ExamplePatch,
                         request: Request, session: SessionDep, embedder: EmbedderDep,
                         services: ServicesDep) -> Response:
    """A new question, passage or answer is embedded again; a new answer, expected_output or
    metadata is checked against the pool's domain first (422 with the reason when it fails:
    nothing changes). Every change is kept in the example's history (GET .../events)."""
    actor = actor_of(request)

    def run() -> Response:
        pool = store.get_pool(session, name)
        example = store.get_example(session, pool, example_id)
        review.update_example(session, pool, example, patch, embedder=embedder,
                              checker=AnswerChecker(services), actor=actor)
        session.flush()
        return commit_answer(session, store.example_out(example, name))

    return await run_in_threadpool(run)


@router.post("/v1/pools/{name}/review", response_model=ReviewOut,
             responses=error_responses(404), summary="Approve or reject many examples at once")
def review_examples(name: PoolName, decision: ReviewIn, request: Request,
                    session: SessionDep) -> ReviewOut:
    pool = store.get_pool(session, name)
    changed, unchanged = review.review(session, pool, decision, actor=actor_of(request))
    return commit_answer(session, ReviewOut(
        changed=[ReviewChangeOut(id=i, previous=p, state=s) for i, p, s in changed],
        unchanged=unchanged))


@router.get("/v1/pools/{name}/examples/{example_id}/events", response_model=EventPage,
            responses=error_responses(404), summary="An example's history: who changed what, when")
def example_events(name: PoolName, example_id: ExampleId, session: SessionDep) -> EventPage:
    pool = store.get_pool(session, name)
    events = review.events(session, pool, example_id)
    if not events:
        store.get_example(session, pool, example_id)  # 404 when it never existed
    return EventPage(items=[event_out(e) for e in events])
