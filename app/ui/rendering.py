"""Templates and the console's route class: every error of a page becomes a page.

The API answers errors as JSON (app/api/errors.py); a person in a browser should see the same
message on a page instead, or be sent to the login form when the server needs a key. `UIRoute`
wraps each console route's handler (its dependencies included) to do that, so the routes stay
as thin as the API's: parse the form, call the service, render.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Any
from urllib.parse import quote, urlsplit

import markdown
import nh3
from fastapi import Request, Response
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse, RedirectResponse
from fastapi.routing import APIRoute
from fastapi.templating import Jinja2Templates
from jinja2 import pass_context
from markupsafe import Markup
from pydantic import BaseModel, ValidationError
from starlette.exceptions import HTTPException

from app.errors import ExemplarError, InvalidInput
from app.examples.limits import ContentLimits
from app.ui import security
from app.ui.job_views import instruction_of
from app.ui.pool_views import answer_lines

HERE = Path(__file__).resolve().parent
templates = Jinja2Templates(directory=HERE / "templates")


def _pretty_json(value: Any) -> str:
    return json.dumps(value, indent=2, ensure_ascii=False, default=str)


def _short(text: Any, limit: int = 120) -> str:
    text = " ".join(str(text or "").split())
    return text if len(text) <= limit else text[: limit - 1] + "…"


templates.env.filters["pretty_json"] = _pretty_json
templates.env.filters["short"] = _short
templates.env.filters["instruction"] = instruction_of


def render_markdown(text: str) -> Markup:
    """Markdown to HTML that is safe to put in a console page: raw HTML is shown as text (a
    report or a pool's description may quote an LLM's output), and the result goes through
    nh3 (the ammonia sanitizer): known tags only, no event attributes, links and images only
    to http(s) or relative addresses (no javascript:, data:, ...).

    >>> str(render_markdown("[a](javascript:alert(1)) [b](/ui/pools) <b>x</b>"))
    '<p><a rel="noopener noreferrer">a</a> <a href="/ui/pools" rel="noopener noreferrer">b</a> &lt;b&gt;x&lt;/b&gt;</p>'
    """
    md = markdown.Markdown(extensions=["tables", "fenced_code", "sane_lists"])
    md.preprocessors.deregister("html_block")
    md.inlinePatterns.deregister("html")
    html = nh3.clean(md.convert(text), url_schemes={"http", "https"},
                     link_rel="noopener noreferrer")
    # Wide tables scroll inside their own box, not the page.
    html = html.replace("<table>", '<div class="table-scroll"><table>').replace(
        "</table>", "</table></div>")
    return Markup(html)


def _operation(value: Any) -> str:
    """A stage-3 operation ({"op": "+", "operand": 5, "name": "extra"}) in words."""
    if isinstance(value, dict) and "op" in value:
        name = f" ({value['name']})" if value.get("name") else ""
        return f"{value['op']} {value.get('operand', '')}{name}".strip()
    return str(value)


def _by_reason(rejected: list[dict[str, Any]]) -> list[tuple[str, list[dict[str, Any]]]]:
    """Rejected candidates grouped by the check they failed, the commonest first."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for item in rejected or []:
        groups.setdefault(str(item.get("reason") or "?"), []).append(item)
    return sorted(groups.items(), key=lambda kv: (-len(kv[1]), kv[0]))


templates.env.filters["by_reason"] = _by_reason
templates.env.filters["markdown"] = lambda text: render_markdown(str(text or ""))
templates.env.filters["lines"] = answer_lines
templates.env.filters["operation"] = _operation
templates.env.globals["name_rule"] = ("letters, digits, _ . and - only, starting with a letter "
                                      "or digit, at most 100 characters")


@pass_context
def _csrf_input(context: Any) -> Markup:
    """`{{ csrf_input() }}` in a template: the hidden CSRF field for a POST form."""
    return security.csrf_input(context["request"])


@pass_context
def _csrf_token(context: Any) -> str:
    return security.csrf_token(context["request"])


templates.env.globals["csrf_input"] = _csrf_input
templates.env.globals["csrf_token"] = _csrf_token


def is_htmx(request: Request) -> bool:
    return request.headers.get("HX-Request") == "true"


def render(request: Request, name: str, status_code: int = 200, **context: Any) -> HTMLResponse:
    """`name` with `context`, plus what every page shows: who is signed in."""
    from app.ui.access import auth_on

    context.setdefault("principal", getattr(request.state, "principal", None))
    context.setdefault("auth_on", auth_on(request))
    response = templates.TemplateResponse(request, name, context, status_code=status_code)
    security.set_cookie_if_new(request, response)
    return response


def redirect(request: Request, url: str) -> Response:
    """A 303 to `url` (htmx: an HX-Redirect, so the whole page changes, not a fragment)."""
    if is_htmx(request):
        return Response(status_code=204, headers={"HX-Redirect": url})
    return RedirectResponse(url, status_code=303)


def parse_form(request: Request, model: type[BaseModel], data: dict[str, Any]) -> Any:
    """`model` from form fields (held to the content limits, as the API's bodies are), or
    InvalidInput naming the first bad field (a 422 page)."""
    context = ContentLimits.of(request.app.state.services.settings).context()
    try:
        return model.model_validate(data, context=context)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(p) for p in err["loc"]) or None
        message = err["msg"].removeprefix("Value error, ")
        raise InvalidInput(f"{field}: {message}" if field else message, field=field) from None


def _error_page(request: Request, status: int, message: str, field: str | None = None) -> Response:
    if status == 401:
        target = quote(request.url.path + (f"?{request.url.query}" if request.url.query else ""))
        return redirect(request, f"/ui/login?next={target}")
    if is_htmx(request):  # into the page's message area, whatever the form's target was
        response = render(request, "_error.html", status_code=status, status=status,
                          message=message, field=field)
        response.headers.update({"HX-Retarget": "#flash", "HX-Reswap": "innerHTML"})
        return response
    return render(request, "error.html", status_code=status, status=status, message=message,
                  field=field, back=_back_link(request))


def _back_link(request: Request) -> str | None:
    """The console page the failed request came from (its Referer, when it is one of ours)."""
    parts = urlsplit(request.headers.get("referer", ""))
    if parts.netloc != request.headers.get("host") or not parts.path.startswith("/ui"):
        return None
    return parts.path + (f"?{parts.query}" if parts.query else "")


class UIRoute(APIRoute):
    """An APIRoute whose errors (domain errors, form validation, 401/403 of the API key check)
    render as pages; a 401 goes to the login form. Every state-changing request must pass the
    CSRF and Origin check first (app/ui/security.py), and every answer carries the console's
    Content-Security-Policy (a route may set its own first)."""

    def get_route_handler(self) -> Callable[[Request], Coroutine[Any, Any, Response]]:
        handler = super().get_route_handler()

        async def handle(request: Request) -> Response:
            try:
                await security.check_request(request)
                response = await handler(request)
            except ExemplarError as exc:
                response = _error_page(request, exc.status_code, exc.message, exc.field)
            except RequestValidationError as exc:
                err = exc.errors()[0] if exc.errors() else {}
                loc = ".".join(str(p) for p in err.get("loc", ())[1:]) or None
                response = _error_page(request, 422, f"{loc}: {err.get('msg', 'invalid')}", loc)
            except HTTPException as exc:
                response = _error_page(request, exc.status_code, str(exc.detail))
            security.add_security_headers(response)
            return response

        return handle
