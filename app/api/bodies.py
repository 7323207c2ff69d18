"""Bounds on what a JSON request body can make the server do, checked before it is parsed.

A 1.5 MB body of 500,000 empty objects once took 12.8 s of the event loop to answer 422 (the
parse, then pydantic's 500,000 errors), and /healthz waited beside it. Every /v1 route now goes
through `BoundedJSONRoute`, which, before FastAPI sees the body:

1. scans the raw bytes for nesting depth and the number of values (`scan_json`: one regex over
   the body that steps over strings; it stops at the first bound passed), so a hostile body is
   refused with 413 before a single object is built;
2. parses it with ``json.loads`` refusing NaN/Infinity, and refuses numbers that overflow to
   infinity and lone surrogates (``"\\ud800"``: valid JSON, but not Unicode text, and no UTF-8
   encoder takes it) with 422;
3. validates the route's body model itself, with the content limits (`ContentLimits`: text
   lengths, batch sizes, JSON depth and size) in pydantic's validation context, where FastAPI
   would validate without one; for a body of `limits.json_thread_bytes` or more, 1-3 run in a worker
   thread (two at a time). An invalid body is answered from there, a valid one reaches FastAPI
   as the validated model, which its validation on the event loop passes through as is.

The byte size itself is bounded earlier, by `app.api.body_limit.BodyLimitMiddleware`.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from typing import Annotated, Any

from anyio import CapacityLimiter, to_thread
from fastapi import HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.routing import APIRoute
from pydantic import TypeAdapter, ValidationError

from app.config import Settings
from app.examples.limits import ContentLimits

_BRACKET = re.compile(rb"[\[\]{}]")
_BACKSLASH = ord("\\")
# Where a lone surrogate can come from: a \uD800-\uDFFF escape, or its UTF-8 form (json.loads
# decodes bytes with "surrogatepass"). A body with neither holds none, and needs no check.
_MAYBE_SURROGATE = re.compile(rb"\\u[dD][89a-fA-F]|\xed[\xa0-\xbf]")


@dataclass(frozen=True)
class JsonLimits:
    max_depth: int
    max_values: int
    thread_bytes: int

    @classmethod
    def of(cls, settings: Settings) -> JsonLimits:
        return cls(settings.limits.max_json_depth, settings.limits.max_json_values, settings.limits.json_thread_bytes)


class BodyRejected(HTTPException):
    """A body refused before FastAPI parsed it (413: too big a structure; 422: not text)."""


def scan_json(body: bytes, limits: JsonLimits) -> None:
    """Refuse (413) a body nested deeper than `max_depth`, or holding more than `max_values`
    values: array items and object members (an empty array or object counts as one). The count
    is commas plus opening brackets outside strings, so it needs no parse.

    Strings are stepped over with ``bytes.find`` (an escaped quote is one preceded by an odd
    run of backslashes); between two strings the counts are C-speed ``bytes.count`` calls.
    Python work is one step per quote and per bracket (brackets are at most `max_values`), and
    no single C call runs longer than one ``find``: in a worker thread the event loop keeps the
    GIL every few milliseconds.

    >>> scan_json(b'{"a": [1, 2, {"b": "[,,,]"}]}', JsonLimits(3, 10, 0))
    >>> scan_json(b'[[[[]]]]', JsonLimits(3, 10, 0))
    Traceback (most recent call last):
    ...
    app.api.bodies.BodyRejected: 413: the JSON body nests deeper than 3 levels (EXEMPLAR_MAX_JSON_DEPTH)
    """
    depth = values = 0
    pos, size = 0, len(body)
    while True:
        quote = body.find(b'"', pos)
        stop = size if quote < 0 else quote
        values += (body.count(b",", pos, stop) + body.count(b"[", pos, stop)
                   + body.count(b"{", pos, stop))
        if values > limits.max_values:
            raise BodyRejected(413, f"the JSON body holds more than {limits.max_values:,} values "
                               "(array items and object members; EXEMPLAR_MAX_JSON_VALUES): "
                               "send fewer items per request")
        for match in _BRACKET.finditer(body, pos, stop):
            if body[match.start()] in b"[{":
                depth += 1
                if depth > limits.max_depth:
                    raise BodyRejected(413, f"the JSON body nests deeper than {limits.max_depth} "
                                       "levels (EXEMPLAR_MAX_JSON_DEPTH)")
            else:
                depth -= 1
        if quote < 0:
            return
        end = quote + 1
        while True:
            close = body.find(b'"', end)
            if close < 0:
                raise BodyRejected(400, f"request body is not valid JSON (at position {quote}): "
                                   "unterminated string; send a JSON object")
            before = close - 1
            while body[before] == _BACKSLASH:
                before -= 1
            if (close - 1 - before) % 2 == 0:
                break
            end = close + 1
        pos = close + 1


def _no_constants(name: str) -> Any:
    raise BodyRejected(422, f"the JSON body holds {name}, which JSON does not have: numbers "
                       "must be finite")


def parse_json(body: bytes, limits: JsonLimits) -> Any:
    """`scan_json`, then the parsed body; 400 when it is not JSON, 422 for NaN, Infinity or a
    lone surrogate anywhere in it."""
    scan_json(body, limits)
    try:
        value = json.loads(body, parse_constant=_no_constants, parse_float=_finite_float)
    except json.JSONDecodeError as exc:
        raise RequestValidationError([{"type": "json_invalid", "loc": ("body", exc.pos),
                                       "msg": "JSON decode error", "input": {},
                                       "ctx": {"error": exc.msg}}], body=None) from None
    except UnicodeDecodeError as exc:
        raise BodyRejected(400, f"the request body is not UTF-8 (byte {exc.start}); send JSON "
                           "text in UTF-8") from None
    except (ValueError, RecursionError) as exc:
        raise BodyRejected(422, f"the JSON body holds a value this service does not take: {exc}"
                           ) from None
    if _maybe_surrogate(body):
        check_text_and_numbers(value)
    return value


def _maybe_surrogate(body: bytes) -> bool:
    # Substring tests are memchr-fast; the regex runs only on bodies that have a candidate.
    if b"\\ud" in body or b"\\uD" in body or b"\xed" in body:
        return _MAYBE_SURROGATE.search(body) is not None
    return False


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise BodyRejected(422, f"the JSON body holds {text[:40]}, a number too large for a "
                           "double (it would be Infinity): numbers must be finite")
    return value


def check_text_and_numbers(value: Any) -> None:
    """422 when `value` (parsed JSON) holds a float that is not finite (``1e999`` parses to
    infinity) or a string with a lone surrogate. One C-speed ``json.dumps`` finds both."""
    try:
        json.dumps(value, ensure_ascii=False, allow_nan=False).encode("utf-8")
    except ValueError as exc:
        if isinstance(exc, UnicodeEncodeError):
            raise BodyRejected(422, "the JSON body holds a lone surrogate (e.g. \"\\ud800\" "
                               "without its pair): text must be valid Unicode") from None
        raise BodyRejected(422, "the JSON body holds a number that is not finite (NaN, "
                           "Infinity or one too large for a double, like 1e999)") from None


def _is_json(request: Request) -> bool:
    content_type = request.headers.get("content-type")
    if not content_type:
        return False  # FastAPI (strict_content_type) does not parse it as JSON either
    media = content_type.split(";", 1)[0].strip().lower()
    return media == "application/json" or (media.startswith("application/")
                                           and media.endswith("+json"))


class BoundedJSONRoute(APIRoute):
    """An APIRoute whose JSON body is bounded, parsed and (when large) validated as the module
    docstring says. Routers of /v1 use it: ``APIRouter(route_class=BoundedJSONRoute)``."""

    def get_route_handler(self):
        handler = super().get_route_handler()
        if self.body_field is None:
            return handler
        body_params = self.dependant.body_params
        # FastAPI validates a single, non-embedded body parameter against the body as a whole:
        # then the same check can run in the thread.
        single = body_params[0] if len(body_params) == 1 and not _embedded(body_params[0]) else None
        adapter = _adapter(single) if single is not None else None

        async def bounded(request: Request):
            if _is_json(request):
                body = await request.body()
                if body:
                    settings = request.app.state.services.settings
                    limits = JsonLimits.of(settings)
                    context = ContentLimits.of(settings).context()
                    if len(body) >= limits.thread_bytes:
                        request._json = await to_thread.run_sync(
                            _parse_and_validate, body, limits, adapter, context,
                            limiter=_body_threads(request))
                    else:
                        request._json = _parse_and_validate(body, limits, adapter, context)
            return await handler(request)

        return bounded


# Large bodies parsed at once: more threads busy with bodies would only take the GIL from the
# event loop more often; the others wait for a turn without holding anything.
_BODY_THREADS = 2


def _body_threads(request: Request) -> CapacityLimiter:
    limiter = getattr(request.app.state, "body_threads", None)
    if limiter is None:
        limiter = request.app.state.body_threads = CapacityLimiter(_BODY_THREADS)
    return limiter


def _embedded(field: Any) -> bool:
    info = getattr(field, "field_info", None)
    return bool(getattr(info, "embed", False))


def _adapter(field: Any) -> TypeAdapter[Any]:
    """What FastAPI validates a body parameter with (its ModelField's own adapter, built the
    same way), so that this route can validate it with a context."""
    return TypeAdapter(Annotated[field.field_info.annotation, field.field_info])


def _parse_and_validate(body: bytes, limits: JsonLimits, adapter: TypeAdapter[Any] | None,
                        context: dict[str, Any]) -> Any:
    """The parsed body, validated (with `context`) when the route takes it whole: then the
    validated value (a model instance) is what FastAPI gets, and it passes FastAPI's own
    validation on the event loop as it is (pydantic does not validate an instance of the model
    again). Errors are FastAPI's, located under ``body``."""
    value = parse_json(body, limits)
    if adapter is None:
        return value
    try:
        return adapter.validate_python(value, from_attributes=True, context=context)
    except ValidationError as exc:
        errors = [{**e, "loc": ("body", *e["loc"])} for e in exc.errors(include_url=False)]
        raise RequestValidationError(errors, body=value) from None
