"""app.telemetry and the LLM client's spans, with an in-memory exporter (no server)."""

from __future__ import annotations

import json
import subprocess
import sys

import httpx
import pytest
from opentelemetry.sdk.trace.export import SimpleSpanProcessor
from opentelemetry.sdk.trace.export.in_memory_span_exporter import InMemorySpanExporter
from opentelemetry.trace import SpanKind, StatusCode

from app import telemetry
from app.jobs.queue import retry_delay_s
from app.llm.client import OpenAICompatClient
from app.llm.errors import LLMRequestRejected


@pytest.fixture
def spans():
    exporter = InMemorySpanExporter()
    tracing = telemetry.Tracing(telemetry.make_provider("test", SimpleSpanProcessor(exporter)))
    previous = telemetry.activate(tracing)
    yield exporter
    telemetry.activate(previous)
    tracing.shutdown()


def test_off_without_an_endpoint_and_nothing_of_the_sdk_is_loaded():
    code = ("import os, sys\n"
            "for k in list(os.environ):\n"
            "    k.startswith('OTEL_') and os.environ.pop(k)\n"
            "from app import telemetry\n"
            "from app.jobs import queue, worker\n"
            "from app.llm import client\n"
            "assert telemetry.setup('x') is None and telemetry.inject() is None\n"
            "with telemetry.span('s', {'a': 1}) as s, telemetry.continued('j', {'traceparent': 'x'}) as j:\n"
            "    assert s is None and j is None\n"
            "print(sorted(m for m in sys.modules if m.startswith('opentelemetry')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_configured_reads_the_standard_variables(monkeypatch):
    for name in ("OTEL_EXPORTER_OTLP_ENDPOINT", "OTEL_EXPORTER_OTLP_TRACES_ENDPOINT", "OTEL_SDK_DISABLED"):
        monkeypatch.delenv(name, raising=False)
    assert not telemetry.configured()
    monkeypatch.setenv("OTEL_EXPORTER_OTLP_TRACES_ENDPOINT", "http://127.0.0.1:4318/v1/traces")
    assert telemetry.configured()
    monkeypatch.setenv("OTEL_SDK_DISABLED", "true")
    assert not telemetry.configured()


def test_the_trace_context_goes_with_the_job_and_comes_back_as_the_parent(spans):
    with telemetry.span("request") as request:
        carrier = telemetry.inject()
    assert carrier["traceparent"].split("-")[1] == format(request.get_span_context().trace_id, "032x")
    with telemetry.continued("job solve", carrier, {"exemplar.job.id": "j1", "none": None}) as job:
        telemetry.mark_error(job, "ValueError: boom")
    [_, finished] = spans.get_finished_spans()
    assert finished.parent.span_id == request.get_span_context().span_id
    assert finished.kind is SpanKind.CONSUMER and dict(finished.attributes) == {"exemplar.job.id": "j1"}
    assert finished.status.status_code is StatusCode.ERROR


def test_client_spans_without_a_parent_are_not_sampled(spans):
    with telemetry.span("poll", client=True):
        pass
    with telemetry.span("job"), telemetry.span("query", client=True):
        pass
    assert [s.name for s in spans.get_finished_spans()] == ["query", "job"]


def _server(request: httpx.Request) -> httpx.Response:
    body = json.loads(request.content)
    if body["prompt"] == "refuse":
        return httpx.Response(400, json={"error": "no"})
    return httpx.Response(200, json={"model": "m-1", "choices": [{"text": " 2", "finish_reason": "stop"}],
                                     "usage": {"prompt_tokens": 4, "completion_tokens": 1}})


def test_each_llm_call_is_a_client_span_with_its_token_counts(spans):
    client = OpenAICompatClient("http://llm.test/v1", transport=httpx.MockTransport(_server))
    with telemetry.span("job"):
        client.completions({"model": "m", "prompt": "1 + 1 =", "max_tokens": 3, "temperature": 0})
        with pytest.raises(LLMRequestRejected):
            client.completions({"model": "m", "prompt": "refuse"})
    call, refused, _job = spans.get_finished_spans()
    assert call.name == "text_completion m" and call.kind is SpanKind.CLIENT
    assert {k: call.attributes[k] for k in (
        "gen_ai.operation.name", "gen_ai.request.model", "gen_ai.request.max_tokens",
        "gen_ai.usage.input_tokens", "gen_ai.usage.output_tokens", "gen_ai.response.model",
        "server.address")} == {
        "gen_ai.operation.name": "text_completion", "gen_ai.request.model": "m",
        "gen_ai.request.max_tokens": 3, "gen_ai.usage.input_tokens": 4,
        "gen_ai.usage.output_tokens": 1, "gen_ai.response.model": "m-1", "server.address": "llm.test"}
    assert tuple(call.attributes["gen_ai.response.finish_reasons"]) == ("stop",)
    assert refused.status.status_code is StatusCode.ERROR
    assert "gen_ai.usage.input_tokens" not in refused.attributes
    assert refused.events[0].name == "exception"


def test_back_off_doubles_per_attempt_within_its_jitter_and_cap():
    import random

    rand = random.Random(7)
    for attempt in range(1, 12):
        full = min(300.0, 2.0 * 2 ** (attempt - 1))
        delays = [retry_delay_s(attempt, 2.0, rand=rand) for _ in range(50)]
        assert all(full / 2 <= d <= full for d in delays)
        assert len(set(delays)) > 1  # jittered
    assert retry_delay_s(5, 0.0) == 0.0
