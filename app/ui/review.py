"""Console pages of the review loop: a pool's examples by review state (approve, reject, the
pool's approval option), one example's edit form and history, and an augment job's accepted
examples (approve, reject) with its rejected candidates grouped by reason.

The forms post to these routes; they call the same services as the API's review routes.
"""

from __future__ import annotations

import json
from collections import Counter
from typing import Annotated, Any
from urllib.parse import urlencode

from fastapi import APIRouter, Depends, Form, Query, Request
from starlette.concurrency import run_in_threadpool

from app.actors import actor_of
from app.api.deps import EmbedderDep, QueueDep, ServicesDep, SessionDep
from app.domains.checks import AnswerChecker
from app.errors import InvalidInput
from app.examples import review, store
from app.examples.review_schemas import ExamplePatch, PoolPatch, ReviewIn
from app.jobs import operations as jobs
from app.ui.access import ui_read, ui_write
from app.ui.rendering import UIRoute, parse_form, redirect, render

router = APIRouter(prefix="/ui/review", route_class=UIRoute, include_in_schema=False)
PAGE = 100
STATE_FILTERS = ("pending", "approved", "rejected", "seed", "all")


def _back(target: str, fallback: str) -> str:
    """Only a console path (the forms send where to go back to)."""
    return target if target.startswith("/ui/") and not target.startswith("//") else fallback


@router.get("/pools/{name}", dependencies=[Depends(ui_read)])
def pool_review_page(request: Request, name: str, session: SessionDep,
                     state: Annotated[str, Query(pattern="^(pending|approved|rejected|seed|all)$")] = "pending",
                     cursor: str | None = None):
    pool = store.get_pool(session, name)
    rows, next_cursor = store.list_examples(
        session, pool, review_state=None if state == "all" else state, cursor=cursor, limit=PAGE)
    next_url = (f"/ui/review/pools/{name}?" + urlencode({"state": state, "cursor": next_cursor})
                if next_cursor else None)
    return render(request, "review_pool.html", pool=store.pool_out(session, pool),
                  examples=rows, state=state, states=STATE_FILTERS, next_url=next_url,
                  here=f"/ui/review/pools/{name}?state={state}",
                  done=request.query_params.get("done"))


@router.post("/pools/{name}/decide", dependencies=[Depends(ui_write)])
def decide(request: Request, name: str, session: SessionDep,
           state: Annotated[str, Form()], ids: Annotated[list[int], Form()] = [],  # noqa: B006
           reason: Annotated[str, Form(max_length=2000)] = "",
           next: Annotated[str, Form()] = ""):
    if not ids:
        raise InvalidInput("tick at least one example first", field="ids")
    decision = parse_form(request, ReviewIn, {"ids": ids, "state": state, "reason": reason.strip() or None})
    pool = store.get_pool(session, name)
    changed, unchanged = review.review(session, pool, decision, actor=actor_of(request))
    session.commit()
    done = f"{len(changed)} set to {decision.state}" + (f", {len(unchanged)} already were"
                                                       if unchanged else "")
    target = _back(next, f"/ui/review/pools/{name}")
    sep = "&" if "?" in target else "?"
    return redirect(request, f"{target}{sep}" + urlencode({"done": done}))


@router.post("/pools/{name}/options", dependencies=[Depends(ui_write)])
def pool_options(request: Request, name: str, session: SessionDep,
                 require_approval: Annotated[str, Form()] = ""):
    patch = PoolPatch(require_approval=require_approval == "on")
    review.update_pool(session, store.get_pool(session, name), patch)
    session.commit()
    verdict = "on" if patch.require_approval else "off"
    return redirect(request, f"/ui/review/pools/{name}?" + urlencode(
        {"done": f"approval before selection: {verdict}"}))


@router.get("/pools/{name}/examples/{example_id}", dependencies=[Depends(ui_read)])
def example_review_page(request: Request, name: str, example_id: int, session: SessionDep):
    pool = store.get_pool(session, name)
    example = store.get_example(session, pool, example_id)
    return render(request, "review_example.html", pool=pool, example=example,
                  events=review.events(session, pool, example_id),
                  metadata_json=json.dumps(example.meta or {}, indent=2, ensure_ascii=False),
                  expected_json=("" if example.expected_output is None else
                                 json.dumps(example.expected_output, ensure_ascii=False)),
                  done=request.query_params.get("done"))


def _json_field(text: str, name: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InvalidInput(f"{name} is not JSON ({exc.msg} at line {exc.lineno})",
                           field=name) from None


@router.post("/pools/{name}/examples/{example_id}", dependencies=[Depends(ui_write)])
async def edit_example(request: Request, name: str, example_id: int, session: SessionDep,
                       embedder: EmbedderDep, services: ServicesDep,
                       question: Annotated[str, Form()], answer: Annotated[str, Form()],
                       passage: Annotated[str, Form()] = "",
                       metadata: Annotated[str, Form()] = "{}",
                       expected_output: Annotated[str, Form()] = "",
                       review_state: Annotated[str, Form()] = "",
                       reason: Annotated[str, Form(max_length=2000)] = ""):
    # form text areas send CRLF line ends; the stored programs use LF
    fields: dict[str, Any] = {"question": question.replace("\r\n", "\n"),
                              "answer": answer.replace("\r\n", "\n"),
                              "passage": passage.replace("\r\n", "\n"),
                              "metadata": _json_field(metadata or "{}", "metadata"),
                              "expected_output": (_json_field(expected_output, "expected_output")
                                                  if expected_output.strip() else None),
                              "reason": reason.strip() or None}
    if review_state:
        fields["review_state"] = review_state
    patch = parse_form(request, ExamplePatch, fields)
    actor = actor_of(request)

    def run() -> None:
        pool = store.get_pool(session, name)
        example = store.get_example(session, pool, example_id)
        review.update_example(session, pool, example, patch, embedder=embedder,
                              checker=AnswerChecker(services), actor=actor)
        session.commit()

    await run_in_threadpool(run)
    return redirect(request, f"/ui/review/pools/{name}/examples/{example_id}?"
                    + urlencode({"done": "saved"}))


@router.get("/jobs/{job_id}", dependencies=[Depends(ui_read)])
async def job_review_page(request: Request, job_id: str, queue: QueueDep, services: ServicesDep):
    job = await run_in_threadpool(jobs.get_job, queue, job_id)
    if job.kind != "augment":
        raise InvalidInput(f"job {job_id} is a {job.kind} job; only augment jobs have candidates "
                           "to review", field="job_id")
    result = job.result or {}
    accepted = result.get("accepted") or []
    rejected = result.get("rejected") or []
    by_reason = Counter(r.get("reason", "unknown") for r in rejected)
    groups = [(reason, count, [r for r in rejected if r.get("reason", "unknown") == reason])
              for reason, count in by_reason.most_common()]
    pool_name = result.get("pool") or (job.payload or {}).get("pool")
    states: dict[int, str] = {}
    if pool_name and accepted:
        states = await run_in_threadpool(_states, services, pool_name, [a["id"] for a in accepted])
    return render(request, "review_job.html", job=job, pool_name=pool_name, accepted=accepted,
                  states=states, groups=groups, here=f"/ui/review/jobs/{job_id}",
                  done=request.query_params.get("done"))


def _states(services: Any, pool_name: str, ids: list[int]) -> dict[int, str]:
    from sqlalchemy import select

    from app.store.models import Example

    with services.sessions() as session:
        pool = store.get_pool(session, pool_name)
        return dict(session.execute(select(Example.id, Example.review_state).where(
            Example.pool_id == pool.id, Example.id.in_(ids))).all())
