"""The console's defences against other sites: a CSRF token on every form, an Origin check on
every state-changing request, and the headers every console answer carries (a
Content-Security-Policy that allows only the service's own scripts and styles).

How to use it (new console routes and templates, e.g. review pages):

- A route on a router with `route_class=UIRoute` (app/ui/rendering.py) needs nothing: UIRoute
  runs `check_request` before the handler of every POST/PUT/PATCH/DELETE and answers a 403
  page when it fails. A console route outside UIRoute adds `dependencies=[Depends(csrf_protect)]`.
- A template puts `{{ csrf_input() }}` inside every `<form method="post">` (a Jinja global, see
  rendering.py); htmx requests send the token as the `X-CSRF-Token` header, which base.html sets
  for the whole page (`hx-headers` on <body>), so `hx-post`/`hx-delete` on any element work too.
- No inline `<script>`, `<style>`, `style="..."`, `on*=` or `hx-on` attributes, and no
  `javascript:` links: the policy blocks them. Behaviour goes into app/ui/static/console.js.

The token is an HMAC of what the browser holds that another site cannot read: the API key
cookie once signed in, else a random HttpOnly cookie set on the first console page (the login
form and servers without keys). It never contains the key. Cookies are shared by every port of
a host, so a page on another port could plant its own cookie; the Origin check is what stops
that page: a browser sends `Origin` on every POST, and it must be this server's (its Host) or
one of EXEMPLAR_CONSOLE_ORIGINS.
"""

from __future__ import annotations

import base64
import hashlib
import hmac
import secrets
from urllib.parse import urlsplit

from fastapi import Request, Response
from markupsafe import Markup, escape

from app.api.auth import CONSOLE_COOKIE
from app.errors import ExemplarError

CSRF_COOKIE = "exemplar_csrf"
CSRF_FIELD = "csrf_token"
CSRF_HEADER = "X-CSRF-Token"
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
_CONTEXT = b"exemplar console csrf v1"
_DEFAULT_PORTS = {"http": 80, "https": 443}

# Every console page: the service's own scripts, styles and images only; no plugins, no
# framing, forms post back to the service.
CONSOLE_CSP = ("default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
               "object-src 'none'; base-uri 'none'; form-action 'self'; frame-ancestors 'none'")
# A file from a report directory opened on its own (an SVG may hold scripts): no script, no
# request, no same-origin rights.
FILE_CSP = "sandbox; default-src 'none'; img-src 'self' data:; style-src 'unsafe-inline'"
SECURITY_HEADERS = {"X-Content-Type-Options": "nosniff", "Referrer-Policy": "same-origin",
                    "X-Frame-Options": "DENY"}


class CSRFRejected(ExemplarError):
    status_code = 403


def _binding(request: Request) -> str | None:
    """The secret the browser holds for this server: the key cookie, else the CSRF cookie (or
    the one this answer is about to set)."""
    return (request.cookies.get(CONSOLE_COOKIE) or request.cookies.get(CSRF_COOKIE)
            or getattr(request.state, "new_csrf_cookie", None))


def _token_for(binding: str) -> str:
    digest = hmac.new(binding.encode("utf-8", "surrogatepass"), _CONTEXT, hashlib.sha256).digest()
    return base64.urlsafe_b64encode(digest).rstrip(b"=").decode("ascii")


def csrf_token(request: Request) -> str:
    """The token the forms of the page being rendered for `request` carry."""
    binding = _binding(request)
    if binding is None:
        binding = request.state.new_csrf_cookie = secrets.token_urlsafe(32)
    return _token_for(binding)


def csrf_input(request: Request) -> Markup:
    return Markup('<input type="hidden" name="{}" value="{}">').format(
        CSRF_FIELD, escape(csrf_token(request)))


def set_cookie_if_new(request: Request, response: Response) -> None:
    """Send the CSRF cookie a page's tokens were made from, when this request made one."""
    value = getattr(request.state, "new_csrf_cookie", None)
    if value is not None:
        response.set_cookie(CSRF_COOKIE, value, httponly=True, samesite="strict", path="/ui",
                            secure=request.url.scheme == "https")


def add_security_headers(response: Response, csp: str = CONSOLE_CSP) -> None:
    response.headers.setdefault("Content-Security-Policy", csp)
    for name, value in SECURITY_HEADERS.items():
        response.headers.setdefault(name, value)


def _host_port(netloc: str, scheme: str | None) -> tuple[str, int | None]:
    parts = urlsplit(f"//{netloc}")
    try:
        port = parts.port
    except ValueError:
        port = -1  # an unparsable port never matches
    if port is None and scheme:
        port = _DEFAULT_PORTS.get(scheme)
    return (parts.hostname or "").lower(), port


def origin_allowed(origin: str, host_header: str, extra: str = "") -> bool:
    """Whether a request from `origin` (its Origin header) is one of this server's own: same
    host and port as the Host header it was sent to, or listed in `extra` (comma-separated).

    >>> origin_allowed("http://127.0.0.1:8000", "127.0.0.1:8000")
    True
    >>> origin_allowed("http://127.0.0.1:8001", "127.0.0.1:8000")   # another port: another site
    False
    >>> origin_allowed("http://evil.example", "127.0.0.1:8000"), origin_allowed("null", "h")
    (False, False)
    >>> origin_allowed("https://console.example", "10.0.0.5:8000", "https://console.example")
    True
    """
    origin = origin.strip().lower().rstrip("/")
    allowed = {o.strip().lower().rstrip("/") for o in extra.split(",") if o.strip()}
    if origin in allowed:
        return True
    parts = urlsplit(origin)
    if parts.scheme not in _DEFAULT_PORTS or not parts.netloc or parts.path:
        return False  # "null" (sandboxed or privacy-stripped), file:, ...
    o_host, o_port = _host_port(parts.netloc, parts.scheme)
    h_host, h_port = _host_port(host_header, None)
    if not h_host or o_host != h_host:
        return False
    # A Host without a port was sent to the origin scheme's default one.
    return o_port == (h_port if h_port is not None else _DEFAULT_PORTS[parts.scheme])


async def check_request(request: Request) -> None:
    """CSRFRejected unless a state-changing request comes from this server's own pages: an
    allowed Origin (or Referer, when a browser sends no Origin) and the page's token, in the
    X-CSRF-Token header or the csrf_token form field."""
    if request.method in SAFE_METHODS:
        return
    source = request.headers.get("origin")
    if source is None and (referer := request.headers.get("referer")):
        parts = urlsplit(referer)
        source = f"{parts.scheme}://{parts.netloc}"
    if source is not None:
        extra = request.app.state.services.settings.auth.console_origins
        if not origin_allowed(source, request.headers.get("host", ""), extra):
            raise CSRFRejected(f"refused: this form was sent from {source[:100]}, not from this "
                               "console's own pages (open the console at its own address, or "
                               "list that origin in EXEMPLAR_CONSOLE_ORIGINS)", field="origin")
    sent = request.headers.get(CSRF_HEADER)
    if sent is None and request.headers.get("content-type", "").startswith(
            ("application/x-www-form-urlencoded", "multipart/form-data")):
        value = (await request.form()).get(CSRF_FIELD)
        sent = value if isinstance(value, str) else None
    binding = request.cookies.get(CONSOLE_COOKIE) or request.cookies.get(CSRF_COOKIE)
    if not sent or binding is None or not hmac.compare_digest(sent, _token_for(binding)):
        raise CSRFRejected("refused: the form's security token is missing or out of date "
                           "(reload the page and send it again)", field=CSRF_FIELD)


def fetched_by_console(request: Request) -> bool:
    """Whether a GET came from this console's own pages or the address bar (Sec-Fetch-Site
    same-origin or none; clients that send no such header are not browsers). A GET that
    would store something (running a selection) runs only then: another site, even a page on
    another port of this host, only gets the filled-in form."""
    return request.headers.get("sec-fetch-site", "none") in ("same-origin", "none")


async def csrf_protect(request: Request) -> None:
    """The same check as a dependency, for a console route that does not use UIRoute."""
    await check_request(request)
