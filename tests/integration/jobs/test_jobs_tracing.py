"""One tabletop solve as one trace: the API (in this process, spans kept by an in-memory
exporter) enqueues the solve with its trace context; a real `exemplar worker` process runs it
and exports its spans over OTLP/HTTP to a receiver on loopback, as it would to Jaeger. The LLM
is the scripted server; selection, the episodes and the check are real."""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import pytest
from jobs_testing import wait_until
from opentelemetry.sdk.trace.export import SimpleSpanProcessor
from opentelemetry.sdk.trace.export.in_memory_span_exporter import InMemorySpanExporter
from opentelemetry.trace import SpanKind, format_span_id, format_trace_id

from app import telemetry
from app.tabletop.tasks import fill_program, task_from_spec
from tests.otlp_receiver import OTLPReceiver

SEEDS = Path(__file__).resolve().parents[3] / "app" / "seeds" / "tabletop.jsonl"
PROGRAMS = Path(__file__).resolve().parents[2] / "data" / "tabletop_programs"
TASK = {"template": "pick_place", "seed": 3}
SERVER, CONSUMER, CLIENT = 2, 5, 3  # opentelemetry.proto Span.SpanKind


@pytest.fixture
def api_spans():
    """Tracing on in this process (the API) with an in-memory exporter, off again after."""
    exporter = InMemorySpanExporter()
    tracing = telemetry.Tracing(telemetry.make_provider("exemplar-api", SimpleSpanProcessor(exporter)))
    previous = telemetry.activate(tracing)
    yield exporter
    telemetry.activate(previous)
    tracing.shutdown()


@pytest.fixture
def fake_llm(fake_llm_server, monkeypatch):
    """The scripted server as the LLM of the app and of the worker (set before both start)."""
    monkeypatch.setenv("EXEMPLAR_LLM_BASE_URL", fake_llm_server.base_url)
    monkeypatch.setenv("EXEMPLAR_LLM_MODEL", "fake-model")
    monkeypatch.setenv("EXEMPLAR_JOB_WAIT_TIMEOUT_S", "300")
    return fake_llm_server


@pytest.fixture
def app(fake_llm, services, api_spans):
    from app.main import create_app

    return create_app(services=services)


@pytest.fixture
def receiver():
    with OTLPReceiver() as running:
        yield running


@pytest.mark.parametrize("db_url", ["sqlite"], indirect=True)
def test_a_solve_is_one_trace_from_the_request_through_the_worker(
        fake_llm, api_spans, receiver, live_url, workers):
    fake_llm_server = fake_llm
    worker = workers.start(lease_s=30, extra_env={
        "OTEL_EXPORTER_OTLP_ENDPOINT": receiver.endpoint, "OTEL_SERVICE_NAME": "exemplar-worker",
        "OTEL_BSP_SCHEDULE_DELAY": "100"})
    http = httpx.Client(base_url=live_url, timeout=300)
    assert http.post("/v1/pools", json={"name": "robot", "domain": "tabletop",
                                        "prompt_format": "cap"}).status_code == 201
    seeds = [json.loads(line) for line in SEEDS.read_text().splitlines() if line.strip()]
    assert http.post("/v1/pools/robot/examples", json={"examples": [
        {"question": s["question"], "answer": s["answer"]} for s in seeds]}).status_code == 201
    task = task_from_spec(TASK)
    correct = fill_program((PROGRAMS / "pick_place.py").read_text(), task)
    fake_llm_server.reply(f"target = get_obj_pos(no_such_name)\n{correct}", correct)

    queued = http.post("/v1/solve", json={"pool": "robot", "task": TASK, "strategy": "fixed",
                                          "retries": 1})
    assert queued.status_code == 202, queued.text
    job = http.get(f"/v1/jobs/{queued.json()['id']}", params={"wait_s": 300}).json()
    assert job["status"] == "succeeded", job
    tries = job["result"]["tries"]
    assert [t["failure"] is None for t in tries] == [False, True]

    # the API: the request's server span, its database spans under it
    [post] = [s for s in api_spans.get_finished_spans()
              if s.kind is SpanKind.SERVER and s.name == "POST /v1/solve"]
    trace_id = format_trace_id(post.context.trace_id)
    api_ids = {format_span_id(s.context.span_id) for s in api_spans.get_finished_spans()
               if format_trace_id(s.context.trace_id) == trace_id}
    assert any(s.attributes.get("db.system") for s in api_spans.get_finished_spans()
               if s.parent is not None and format_trace_id(s.context.trace_id) == trace_id)

    # the worker: its job span continues the request's trace
    jobs = wait_until(lambda: [s for s in receiver.spans() if s.name == "job solve"], 60)
    [job_span] = jobs
    assert job_span.service == "exemplar-worker" and job_span.kind == CONSUMER
    assert job_span.trace_id == trace_id and job_span.parent_id in api_ids
    assert job_span.attributes["exemplar.job.id"] == job["id"]
    assert job_span.attributes["exemplar.job.outcome"] == "succeeded"
    assert job_span.attributes["exemplar.request_id"] == queued.headers["x-request-id"]

    def worker_spans():
        spans = receiver.spans()
        # the last span of the job (its result's database write) is in: nothing is pending
        return spans if any(s.parent_id == job_span.span_id and s.attributes.get("db.system")
                            for s in spans) else None

    spans = wait_until(worker_spans, 30)
    by_id = {s.span_id: s for s in spans}
    # an idle worker's polls and heartbeats start no trace: everything it sent is this solve
    assert {s.trace_id for s in spans} == {trace_id}

    def under_job(span) -> bool:
        while span.parent_id in by_id:
            span = by_id[span.parent_id]
        return span is job_span or span.span_id == job_span.span_id

    assert all(under_job(s) for s in spans if s is not job_span)
    [selection] = [s for s in spans if s.name == "selection"]
    assert selection.parent_id == job_span.span_id
    assert selection.attributes["exemplar.pool"] == "robot"
    assert selection.attributes["exemplar.selection.strategy"] == "fixed"
    steps = {s.name for s in spans if s.parent_id == selection.span_id}
    assert {"selection.pool", "selection.features", "selection.metrics", "selection.select",
            "selection.render"} <= steps

    llm_calls = [s for s in spans if s.name == "text_completion fake-model"]
    assert len(llm_calls) == 2 and all(s.kind == CLIENT for s in llm_calls)
    assert [(s.attributes["gen_ai.usage.input_tokens"], s.attributes["gen_ai.usage.output_tokens"])
            for s in llm_calls] == [(t["prompt_tokens"], t["completion_tokens"]) for t in tries]
    for call in llm_calls:  # the HTTP request itself, from the httpx instrumentation
        assert any(s.parent_id == call.span_id and s.attributes.get("http.request.method", s.attributes.get("http.method")) == "POST"
                   for s in spans)

    runs = [s for s in spans if s.name == "sandbox.run"]
    assert len(runs) == 2 and all(s.attributes["exemplar.sandbox.profile"] == "tabletop" for s in runs)
    assert all(s.attributes.get("exemplar.sandbox.error") is None for s in runs)
    assert worker.poll() is None
