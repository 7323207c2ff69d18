"""Console pages that run a question: the select playground (Scheme 1 beside top_k, mmr and
fixed) and solve (select, prompt, generate, run, retry). Both call the services the API's
/v1/select and /v1/solve call. Both store what the API's would (LLM calls and their cache, a
tabletop job), so running them needs a write key, as the API's POSTs do; a read key sees the
forms."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Form, Query, Request
from starlette.concurrency import run_in_threadpool

from app.api.deps import ServicesDep, SessionDep
from app.examples import store as examples
from app.selection.schemas import SelectIn
from app.solve import SolveIn, check_request, solve
from app.solve.jobs import submit_solve
from app.solve.solver import TABLETOP_DOMAIN
from app.tabletop.tasks import TEMPLATES
from app.ui import pool_views, security
from app.ui.access import require_write, ui_read, ui_write
from app.ui.rendering import UIRoute, is_htmx, parse_form, redirect, render

router = APIRouter(prefix="/ui", route_class=UIRoute, include_in_schema=False,
                   dependencies=[Depends(ui_read)])
BASELINES = ("top_k", "mmr", "fixed")


@router.get("/select")
async def select_page(
    request: Request, session: SessionDep, services: ServicesDep,
    pool: Annotated[str, Query(max_length=100)] = "",
    question: Annotated[str, Query(max_length=100_000)] = "",
    passage: Annotated[str, Query(max_length=100_000)] = "",
    max_examples: Annotated[str, Query(max_length=10)] = "",
):
    """The form; with a pool and a question, the four strategies' selections for it."""
    form = {"pool": pool, "question": question, "passage": passage, "max_examples": max_examples}
    context: dict[str, Any] = {"form": form, "pools": examples.list_pools(session)}
    if pool and question.strip() and not security.fetched_by_console(request):
        context["from_elsewhere"] = True
    elif pool and question.strip():
        require_write(request)
        selection = services.selection if services.loaded("embedder") else _embedder_loading()
        body = {"pool": pool, "question": question, "passage": passage or None}
        if max_examples.strip():
            body["max_examples"] = _int(max_examples, "max_examples")
        spec = parse_form(request, SelectIn, body)

        def run(strategy: str):
            return selection.select(spec.pool, spec.question, passage=spec.passage,
                                    overrides=spec.overrides(), strategy=strategy, order=spec.order)

        context["main"] = await run_in_threadpool(run, "scheme1")
        context["baselines"] = [await run_in_threadpool(run, s) for s in BASELINES]
        chosen = {e.id for e in context["main"].examples}
        context["overlap"] = {r.strategy: (sum(e.id in chosen for e in r.examples),
                                           [e for e in r.examples if e.id not in chosen])
                              for r in context["baselines"]}
        pool_row = examples.get_pool(session, spec.pool)
        context["coverage"] = pool_views.concept_coverage(session, pool_row)
        context["calibration"] = (pool_row.selection_params or {}).get("calibration")
        context["questions"] = {e.id: e.question for r in [context["main"], *context["baselines"]]
                                for e in r.examples}
        context["questions"].update(_trace_questions(session, context["main"]))
    if is_htmx(request) and "main" in context:
        return render(request, "_selection.html", **context)
    return render(request, "select.html", **context)


@router.get("/solve")
def solve_page(request: Request, session: SessionDep, pool: str = ""):
    return render(request, "solve.html", pools=examples.list_pools(session),
                  templates=sorted(TEMPLATES), form={"pool": pool, "strategy": "scheme1",
                                                     "retries": "1"})


@router.post("/solve", dependencies=[Depends(ui_write)])
async def run_solve(
    request: Request, session: SessionDep, services: ServicesDep,
    pool: Annotated[str, Form()], question: Annotated[str, Form()] = "",
    passage: Annotated[str, Form()] = "", strategy: Annotated[str, Form()] = "scheme1",
    retries: Annotated[str, Form()] = "0", expected: Annotated[str, Form()] = "",
    template: Annotated[str, Form()] = "", seed: Annotated[str, Form()] = "0",
):
    """Math: solved now, the result below the form. Tabletop: a `solve` job for the worker;
    the browser goes to the job's page."""
    body: dict[str, Any] = {"pool": pool, "strategy": strategy, "retries": _int(retries, "retries"),
                            "question": question.strip() or None, "passage": passage or None}
    if template:
        body["task"] = {"template": template, "seed": _int(seed, "seed")}
    if expected.strip():
        body["expected"] = _number(expected.strip())
    spec = parse_form(request, SolveIn, body)
    domain, _problem = await run_in_threadpool(check_request, services, spec)
    if domain == TABLETOP_DOMAIN:
        job = await submit_solve(services.queue, spec, services.settings)
        return redirect(request, f"/ui/jobs/{job.id}")
    out = (await run_in_threadpool(solve, services, spec)).out
    form = {"pool": pool, "question": question, "passage": passage, "strategy": strategy,
            "retries": retries, "expected": expected}
    if is_htmx(request):
        return render(request, "_solved.html", solved=out)
    return render(request, "solve.html", pools=examples.list_pools(session),
                  templates=sorted(TEMPLATES), form=form, solved=out)


def _trace_questions(session, result) -> dict[int, str]:
    """The questions of the examples a trace names but did not choose (pruned ones)."""
    from app.store.models import Example

    ids = {step.pruned for step in result.trace if step.pruned is not None}
    return {i: e.question for i in ids if (e := session.get(Example, i)) is not None}


def _int(text: str, field: str) -> int:
    from app.errors import InvalidInput

    try:
        return int(text.strip() or "0")
    except ValueError:
        raise InvalidInput(f"{field}: a whole number, not {text!r}", field=field) from None


def _number(text: str) -> float | str | list[Any] | dict[str, Any]:
    """A number, a JSON list or object (a python pool's expected ans), else the text."""
    if text[:1] in "[{":
        import json

        try:
            return json.loads(text)
        except json.JSONDecodeError:
            return text
    try:
        return float(text.replace(",", ""))
    except ValueError:
        return text


def _embedder_loading():
    from app.errors import Unavailable

    raise Unavailable("the embedding model is still loading; retry in a few seconds")
