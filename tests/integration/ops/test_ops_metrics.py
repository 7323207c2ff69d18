"""/metrics after a select (with LLM calls), a solve, executes with each kind of outcome and a
tabletop job: the series of app/metrics.py, on both databases."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient
from prometheus_client.parser import text_string_to_metric_families

from app.job_kinds import register_job_kinds
from app.jobs.worker import Worker
from app.main import create_app
from app.services import build_services
from tests.integration.selection.conftest import POT_PROMPTS


def _samples(client) -> dict[tuple[str, tuple], float]:
    r = client.get("/metrics")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/plain")
    out = {}
    for family in text_string_to_metric_families(r.text):
        for s in family.samples:
            out[(s.name, tuple(sorted(s.labels.items())))] = s.value
    return out


def _sum(samples, name, **labels) -> float:
    want = set(labels.items())
    return sum(v for (n, lab), v in samples.items() if n == name and want <= set(lab))


@pytest.fixture
def metered(settings, embedder, fake_llm_server):
    settings = settings.override(llm={"base_url": fake_llm_server.base_url, "model": "fake", "retries": 0},
                                 # every select asks the LLM (its cache answers)
                                 selection={"feature_cache_size": 0})
    services = build_services(settings, embedder=embedder)
    with TestClient(create_app(services=services)) as client:
        yield client, services, fake_llm_server
    services.close()


def test_metrics_show_requests_llm_sandbox_and_jobs(metered):
    client, services, fake_llm = metered
    before = _samples(client)

    assert client.post("/v1/pools", json={"name": "pot", "domain": "math"}).status_code == 201
    seeds = [json.loads(line) for line in POT_PROMPTS.read_text().splitlines() if line.strip()]
    r = client.post("/v1/pools/pot/examples", json={"examples": [
        {"question": s["question"], "answer": s["answer"]} for s in seeds]})
    assert r.status_code == 201
    question = {"pool": "pot", "question": "A shop sells 12 pens a day for 5 days. How many pens?"}
    for _ in range(2):  # the second time the LLM's answers come from the cache
        assert client.post("/v1/select", json=question).status_code == 200
    fake_llm.reply("pens = 12 * 5\nans = pens")
    solved = client.post("/v1/solve", json={**question, "strategy": "fixed"})
    assert solved.status_code == 200 and solved.json()["ans"] == 60, solved.text

    programs = {"ok": {"code": "ans = 6 * 7"},
                "error": {"code": "ans = 1 / 0"},
                "timeout": {"code": "while True:\n    pass", "timeout_s": 0.5},
                "violation": {"code": "ans = open('/etc/passwd').read()"}}
    for outcome, body in programs.items():
        r = client.post("/v1/execute", json=body)
        assert r.status_code == 200, r.text
        assert (r.json()["error"] is None) == (outcome == "ok")

    robot = {"kind": "tabletop", "code": "put_first_on_second('red block', 'blue bowl')",
             "scene": {"objects": ["red block", "blue bowl"], "seed": 1}}
    r = client.post("/v1/execute", json=robot, headers={"X-Request-ID": "robot-req-1"})
    assert r.status_code == 202 and r.headers["x-request-id"] == "robot-req-1"
    job_id = r.json()["id"]
    queued = _samples(client)
    assert _sum(queued, "exemplar_jobs", kind="tabletop", state="queued") == 1
    assert _sum(queued, "exemplar_job_queue_oldest_age_seconds") >= 0
    register_job_kinds()
    Worker(services.queue, services=services, lease_s=30, poll_s=0.05).run(stop_when_idle=True)
    job = client.get(f"/v1/jobs/{job_id}").json()
    assert job["status"] == "succeeded", job
    assert services.queue.get(job_id)["request_id"] == "robot-req-1"

    after = _samples(client)

    def grew(name, **labels):
        return _sum(after, name, **labels) - _sum(before, name, **labels)

    hist = "exemplar_http_request_duration_seconds_count"
    assert grew(hist, route="/v1/select", status="200", method="POST") == 2
    assert grew(hist, route="/v1/solve", status="200", method="POST") == 1
    assert grew("exemplar_llm_calls_total", role="code_generation", outcome="ok") >= 1
    assert grew(hist, route="/v1/execute", status="200") == 4
    assert grew(hist, route="/v1/execute", status="202") == 1
    assert grew(hist, route="/v1/pools/{name}/examples", status="201") == 1
    roles = {dict(lab)["role"] for (n, lab) in after if n == "exemplar_llm_calls_total"}
    assert roles, "no LLM call was counted"
    assert grew("exemplar_llm_calls_total", outcome="ok") >= 1
    assert grew("exemplar_llm_cache_hits_total") >= 1
    assert grew("exemplar_llm_tokens_total", type="prompt") > 0
    for outcome in programs:
        expected = 2 if outcome == "ok" else 1  # the solve's program ran ok too
        assert grew("exemplar_sandbox_runs_total", pool="math_lite", outcome=outcome) == expected, outcome
    assert grew("exemplar_sandbox_runs_total", pool="tabletop", outcome="ok") >= 1
    assert _sum(after, "exemplar_jobs", kind="tabletop", state="succeeded") == 1
    assert _sum(after, "exemplar_jobs", kind="tabletop", state="queued") == 0
    assert _sum(after, "exemplar_job_queue_oldest_age_seconds") == 0
    assert _sum(after, "exemplar_database_up") == 1
