"""The console: server-rendered pages over the service at /ui, for the people who curate pools
and read results (pools and lineage, the select playground, solve, jobs, bench reports).

Jinja2 templates (`templates/`) with htmx (`static/htmx.min.js`, 2.0.11 from npm, its licence
beside it) for the live parts; every asset is served by the service itself (no CDN, no build
step). Pages call the same services the API's routes call, through the same dependencies, and
the same API key check (app/api/auth.py), which reads the key from the login form's cookie.
"""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, Depends, FastAPI, Request
from fastapi.responses import RedirectResponse
from fastapi.staticfiles import StaticFiles

from app.api.deps import QueueDep, SessionDep, SettingsDep
from app.evaluation.report import reports_root
from app.examples import store as examples
from app.ui import access, jobs, playground, pools, reports, review
from app.ui.rendering import UIRoute, render

STATIC = Path(__file__).resolve().parent / "static"

home = APIRouter(route_class=UIRoute, include_in_schema=False)


@home.get("/ui", dependencies=[Depends(access.ui_read)])
def home_page(request: Request, session: SessionDep, queue: QueueDep, settings: SettingsDep):
    return render(request, "home.html", pools=examples.list_pools(session),
                  origins=examples.origin_counts(session), job_counts=queue.counts(),
                  reports=reports.find_reports(reports_root(settings))[:5])


@home.get("/")
def root() -> RedirectResponse:
    return RedirectResponse("/ui", status_code=307)


def install_ui(app: FastAPI) -> None:
    """Mount the console's assets and pages on `app`."""
    app.mount("/ui/static", StaticFiles(directory=STATIC), name="ui-static")
    for router in (home, access.router, pools.router, playground.router, jobs.router,
                   reports.router, review.router):
        app.include_router(router)
