"""Traces with OpenTelemetry: off unless `OTEL_EXPORTER_OTLP_ENDPOINT` (or
`OTEL_EXPORTER_OTLP_TRACES_ENDPOINT`) is set, and then every process exports OTLP/HTTP there.

When it is on, the API traces every request (FastAPI instrumentation), every database query
(SQLAlchemy) and every outgoing HTTP call (httpx: the LLM server, a remote embedder); the job
queue stores the enqueuing request's W3C trace context with the job (`jobs.trace_context`, as it
stores the request id) and the worker runs each attempt in a `job <kind>` span that continues
that trace, so one `/v1/solve` is one trace across the API, the worker and the LLM server's
calls. The service's own spans (`span`): selection's steps, each LLM call with its token counts
(`gen_ai.usage.*`), each sandbox run.

Traces start at a request or a job: a root span of kind CLIENT (a worker's claim polls and
heartbeats, a readiness probe's LLM call) is not sampled, so an idle worker sends nothing.

When it is off, nothing of the SDK is imported or set up: `span` returns a shared no-op context
manager and `inject` None; the cost is one attribute read.

The standard variables apply: OTEL_SERVICE_NAME (default exemplar-api / exemplar-worker),
OTEL_RESOURCE_ATTRIBUTES, OTEL_TRACES_SAMPLER(_ARG), OTEL_EXPORTER_OTLP_HEADERS,
OTEL_PYTHON_FASTAPI_EXCLUDED_URLS, OTEL_SDK_DISABLED=true (off even with an endpoint).

    tracing = setup("exemplar-worker")      # None when no endpoint is configured
    with span("selection.features", {"exemplar.pool": "math"}):
        ...
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Iterator, Mapping, Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the SDK is imported only when tracing is on
    from fastapi import FastAPI
    from opentelemetry.context import Context
    from opentelemetry.instrumentation.sqlalchemy.engine import EngineTracer
    from opentelemetry.sdk.trace import SpanProcessor, TracerProvider
    from opentelemetry.sdk.trace.sampling import Sampler, SamplingResult
    from opentelemetry.trace import Link, Span, SpanKind, Tracer, TraceState
    from opentelemetry.util.types import Attributes
    from sqlalchemy import Engine

log = logging.getLogger("exemplar.telemetry")

ENDPOINT_VARIABLES = ("OTEL_EXPORTER_OTLP_ENDPOINT", "OTEL_EXPORTER_OTLP_TRACES_ENDPOINT")
_NOOP = contextlib.nullcontext()
AttributeValue = str | bool | int | float | Sequence[str]


def configured() -> bool:
    """Whether the environment asks for traces."""
    if os.environ.get("OTEL_SDK_DISABLED", "").strip().lower() == "true":
        return False
    return any(os.environ.get(name, "").strip() for name in ENDPOINT_VARIABLES)


class Tracing:
    """A process's tracer provider and what it instruments; `shutdown` flushes and stops it."""

    def __init__(self, provider: TracerProvider) -> None:
        from app import __version__

        self.provider = provider
        self.tracer: Tracer = provider.get_tracer("exemplar", __version__)
        self._engines: list[EngineTracer] = []
        self._httpx = False

    def instrument_app(self, app: FastAPI) -> None:
        from opentelemetry.instrumentation.fastapi import FastAPIInstrumentor

        # no spans for each ASGI send/receive message: the request's span is what matters
        FastAPIInstrumentor.instrument_app(app, tracer_provider=self.provider,
                                           exclude_spans=["receive", "send"])

    def instrument_engine(self, engine: Engine) -> None:
        # EngineTracer (what SQLAlchemyInstrumentor.instrument(engine=...) builds) directly: the
        # instrumentor is a process-wide singleton that instruments once, and a process may
        # hold several engines (tests do).
        from opentelemetry.instrumentation.sqlalchemy.engine import EngineTracer
        from opentelemetry.metrics import get_meter
        from opentelemetry.semconv._incubating.metrics.db_metrics import (
            create_db_client_connection_count,
        )

        meter = get_meter("opentelemetry.instrumentation.sqlalchemy")
        self._engines.append(EngineTracer(
            self.provider.get_tracer("opentelemetry.instrumentation.sqlalchemy"), engine,
            create_db_client_connection_count(meter)))

    def instrument_httpx(self) -> None:
        from opentelemetry.instrumentation.httpx import HTTPXClientInstrumentor

        instrumentor = HTTPXClientInstrumentor()
        if not instrumentor.is_instrumented_by_opentelemetry:
            instrumentor.instrument(tracer_provider=self.provider)
            self._httpx = True

    def shutdown(self) -> None:
        if self._httpx:
            from opentelemetry.instrumentation.httpx import HTTPXClientInstrumentor

            HTTPXClientInstrumentor().uninstrument()
            self._httpx = False
        if self._engines:
            # a class-wide list: every EngineTracer's listeners go (a process has one Tracing)
            with contextlib.suppress(Exception):
                self._engines[0].remove_all_event_listeners()
        self._engines.clear()
        self.provider.shutdown()


_active: Tracing | None = None


def active() -> Tracing | None:
    return _active


def activate(tracing: Tracing | None) -> Tracing | None:
    """Make `tracing` the process's (None: off again); the previous one is returned, not shut
    down. `setup` calls it; a test activates a provider with an in-memory exporter."""
    global _active
    previous, _active = _active, tracing
    return previous


def make_provider(service_name: str, *processors: SpanProcessor) -> TracerProvider:
    """A tracer provider named `service_name` (OTEL_SERVICE_NAME wins) that samples what the
    OTEL_TRACES_SAMPLER variables say (default: everything) but no CLIENT span without a parent."""
    from opentelemetry.sdk.resources import SERVICE_NAME, Resource
    from opentelemetry.sdk.trace import TracerProvider
    from opentelemetry.sdk.trace.sampling import ParentBased, _get_from_env_or_default

    resource = Resource.create({SERVICE_NAME: os.environ.get("OTEL_SERVICE_NAME") or service_name})
    root = _get_from_env_or_default()
    provider = TracerProvider(resource=resource, sampler=ParentBased(_NoClientRoots(root)),
                              shutdown_on_exit=False)
    for processor in processors:
        provider.add_span_processor(processor)
    return provider


def setup(service_name: str) -> Tracing | None:
    """The process's tracing: the active one, else one exporting OTLP/HTTP where the OTEL_*
    variables say (activated, httpx instrumented), else None (nothing set up)."""
    if _active is not None:
        return _active
    if not configured():
        return None
    from opentelemetry.exporter.otlp.proto.http.trace_exporter import OTLPSpanExporter
    from opentelemetry.sdk.trace.export import BatchSpanProcessor

    tracing = Tracing(make_provider(service_name, BatchSpanProcessor(OTLPSpanExporter())))
    tracing.instrument_httpx()
    activate(tracing)
    log.info("traces: OTLP/HTTP to %s as %s", _endpoint(), service_name)
    return tracing


def shutdown() -> None:
    """Flush and stop the active tracing (end of a process)."""
    tracing = activate(None)
    if tracing is not None:
        tracing.shutdown()


def span(name: str, attributes: Mapping[str, AttributeValue | None] | None = None, *,
         client: bool = False):
    """A context manager: a span named `name` (of kind CLIENT with `client`), child of the
    current one, while tracing is on (None attributes are left out); a no-op otherwise. It
    yields the span (None when off)."""
    if _active is None:
        return _NOOP
    from opentelemetry.trace import SpanKind

    return _active.tracer.start_as_current_span(
        name, kind=SpanKind.CLIENT if client else SpanKind.INTERNAL,
        attributes=_present(attributes))


def _present(attributes: Mapping[str, AttributeValue | None] | None) -> dict[str, AttributeValue]:
    return {k: v for k, v in (attributes or {}).items() if v is not None}


def set_attributes(target: Span | None, attributes: Mapping[str, AttributeValue | None]) -> None:
    """Set attributes on a span `span` yielded (nothing when tracing is off)."""
    if target is not None:
        target.set_attributes(_present(attributes))


def mark_error(target: Span | None, description: str) -> None:
    """Give a span the ERROR status (nothing when tracing is off)."""
    if target is not None:
        from opentelemetry.trace import Status, StatusCode

        target.set_status(Status(StatusCode.ERROR, description[:500]))


def inject() -> dict[str, str] | None:
    """The current trace context as W3C headers ({"traceparent": ...}), to store with a job;
    None when tracing is off or no span is current."""
    if _active is None:
        return None
    from opentelemetry.trace.propagation.tracecontext import TraceContextTextMapPropagator

    carrier: dict[str, str] = {}
    TraceContextTextMapPropagator().inject(carrier)
    return carrier or None


@contextlib.contextmanager
def continued(name: str, carrier: Mapping[str, str] | None,
              attributes: Mapping[str, AttributeValue | None] | None = None,
              ) -> Iterator[Span | None]:
    """A CONSUMER span `name` continuing the trace in `carrier` (what `inject` stored), or a
    new trace without one; a no-op while tracing is off. The worker runs each job in one."""
    if _active is None:
        yield None
        return
    from opentelemetry.trace import SpanKind
    from opentelemetry.trace.propagation.tracecontext import TraceContextTextMapPropagator

    parent = TraceContextTextMapPropagator().extract(dict(carrier or {}))
    with _active.tracer.start_as_current_span(
            name, context=parent, kind=SpanKind.CONSUMER,
            attributes=_present(attributes)) as current:
        yield current


def _endpoint() -> str:
    return (os.environ.get("OTEL_EXPORTER_OTLP_TRACES_ENDPOINT")
            or os.environ.get("OTEL_EXPORTER_OTLP_ENDPOINT", ""))


class _NoClientRoots:
    """Sampler: CLIENT spans without a parent are dropped; the rest is `root`'s decision."""

    def __init__(self, root: Sampler) -> None:
        self.root = root

    def should_sample(self, parent_context: Context | None, trace_id: int, name: str,
                      kind: SpanKind | None = None, attributes: Attributes = None,
                      links: Sequence[Link] | None = None,
                      trace_state: TraceState | None = None) -> SamplingResult:
        from opentelemetry.sdk.trace.sampling import Decision, SamplingResult
        from opentelemetry.trace import SpanKind

        if kind is SpanKind.CLIENT:
            return SamplingResult(Decision.DROP)
        return self.root.should_sample(parent_context, trace_id, name, kind, attributes, links,
                                       trace_state)

    def get_description(self) -> str:
        return f"NoClientRoots{{{self.root.get_description()}}}"
