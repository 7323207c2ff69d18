"""An augment job whose LLM endpoint is down, slow past its timeout, or answers garbage part way
(tests/llm_fixtures.py's scriptable server; a real worker loop, sandbox and embedder): the job
is retried and then failed with the reason, or finishes with each bad try rejected; what the
database holds is exactly what the job reports, nothing half-written. Both databases."""

from __future__ import annotations

import socket

import pytest
from fastapi.testclient import TestClient

from app.job_kinds import register_job_kinds
from app.jobs.worker import Worker
from app.main import create_app
from app.services import build_services

SEEDS = [
    {"question": "Sam has 5 apples and buys 3 more. How many apples does he have?",
     "answer": "apples = 5\nbought = 3\nans = apples + bought"},
    {"question": "A box holds 6 eggs. How many eggs are in 4 boxes?",
     "answer": "eggs_per_box = 6\nboxes = 4\nans = eggs_per_box * boxes"},
]


def _closed_port_url() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    return f"http://127.0.0.1:{port}/v1"  # nothing listens there any more


def _augment(settings, embedder, base_url, **llm):
    """Run one augment job over SEEDS to its end; (job, augmented examples, services)."""
    settings = settings.override(llm={"base_url": base_url, "model": "fake", "retries": 0, "backoff_s": 0,
                                      **llm}, jobs={"max_attempts": 2})
    register_job_kinds()
    services = build_services(settings, embedder=embedder)
    try:
        with TestClient(create_app(services=services)) as client:
            assert client.post("/v1/pools", json={"name": "m", "domain": "math"}).status_code == 201
            assert client.post("/v1/pools/m/examples", json={"examples": SEEDS}).status_code == 201
            r = client.post("/v1/augment", json={"pool": "m", "stages": [1, 3], "iterations": 1,
                                                 "retries": 0})
            assert r.status_code == 202, r.text
            Worker(services.queue, services=services, lease_s=30, poll_s=0.05).run(
                stop_when_idle=True)
            job = client.get(f"/v1/jobs/{r.json()['id']}").json()
            stored = client.get("/v1/pools/m/examples",
                                params={"origin": "augmented", "limit": 500}).json()["items"]
            return job, stored
    finally:
        services.close()


def test_llm_down_retries_then_fails_with_the_reason(settings, embedder):
    job, stored = _augment(settings, embedder, _closed_port_url())
    assert job["status"] == "failed"
    assert job["attempts"] == 2
    assert job["error"]["type"] == "RetryableJobError"
    assert "LLMUnavailable" in job["error"]["message"]
    assert stored == []


def test_llm_slower_than_its_timeout_rejects_each_try(settings, embedder, fake_llm_server):
    fake_llm_server.default = "silent"
    job, stored = _augment(settings, embedder, fake_llm_server.base_url, timeout_s=0.5)
    assert job["status"] == "succeeded", job["error"]
    result = job["result"]
    assert result["accepted"] == [] and stored == []
    assert len(result["rejected"]) >= len(SEEDS)
    assert result["counts"]["llm_calls"] >= len(SEEDS)


@pytest.mark.parametrize("behaviour", ["garbage", "json_list", "no_choices"])
def test_garbage_in_the_middle_is_a_rejected_try_and_nothing_half_written(
        settings, embedder, fake_llm_server, behaviour):
    fake_llm_server.script.extend(["ok", behaviour, behaviour, "ok"])
    fake_llm_server.default = behaviour
    job, stored = _augment(settings, embedder, fake_llm_server.base_url)
    assert job["status"] == "succeeded", job["error"]
    result = job["result"]
    assert sorted(e["id"] for e in stored) == sorted(a["id"] for a in result["accepted"])
    for e in stored:  # each stored example is whole: lineage, embedding, executed output
        assert e["parent_id"] is not None and e["stage"] in (1, 3)
        assert e["embedding"]["dim"] > 0 and e["expected_output"] is not None
    assert result["rejected"], "the garbled completions were not reported"
    assert fake_llm_server.connections >= 3
