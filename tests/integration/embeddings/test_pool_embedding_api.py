"""A pool records its encoder; another encoder's writes and selections are a 409 naming both;
POST /v1/pools/{name}/reembed rebuilds the vectors as a job and switches the pool (both
databases, a real worker loop in this process, the remote encoder against a fake endpoint)."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.core.texts import embedded_text
from app.embedders.remote import RemoteEmbedder
from app.job_kinds import register_job_kinds
from app.jobs.worker import Worker
from app.main import create_app
from app.services import build_services
from tests.embedding_fixtures import FakeEmbeddingsServer, fake_vector

NO_LLM = {"concept": 0, "similarity": 0}
EXAMPLES = [
    {"question": "Tom has 3 apples and buys 4 more. How many apples?", "answer": "ans = 3 + 4"},
    {"question": "A pen costs 2 dollars. What do 5 pens cost?", "answer": "ans = 2 * 5"},
    {"question": "Sara read 12 pages and then 8. How many pages?", "answer": "a = 12\nans = a + 8",
     "passage": "Sara likes books."},
]


@pytest.fixture
def fake_endpoint():
    server = FakeEmbeddingsServer(dim=8, model="fake-embed")
    yield server
    server.close()


@pytest.fixture
def remote_client(settings, fake_endpoint):
    """A second service on the same database whose encoder is the remote fake-embed."""
    embedder = RemoteEmbedder(fake_endpoint.base_url, model="fake-embed", backoff_s=0.01)
    with build_services(settings, embedder=embedder) as services, \
            TestClient(create_app(services=services)) as client:
        client.services = services
        yield client


def run_jobs(services) -> None:
    register_job_kinds()
    Worker(services.queue, kinds=["reembed"], poll_s=0.05, services=services).run(stop_when_idle=True)


def test_pool_records_its_encoder_and_refuses_another(client, remote_client):
    assert client.post("/v1/pools", json={"name": "p", "domain": "math"}).status_code == 201
    assert client.get("/v1/pools/p").json()["embedding_model"] is None
    assert client.post("/v1/pools/p/examples", json={"examples": EXAMPLES}).status_code == 201
    pool = client.get("/v1/pools/p").json()
    assert (pool["embedding_model"], pool["embedding_dim"]) == ("all-MiniLM-L6-v2", 384)

    r = remote_client.post("/v1/pools/p/examples", json={"examples": [
        {"question": "Another question?", "answer": "ans = 1"}]})
    assert r.status_code == 409, r.text
    detail = r.json()["detail"]
    assert "'all-MiniLM-L6-v2' (dim 384)" in detail and "'fake-embed' (dim 8)" in detail
    assert "exemplar reembed --pool p" in detail and r.json()["field"] == "pool"
    r = remote_client.post("/v1/select", json={"pool": "p", "question": "How many pens?",
                                               "weights": NO_LLM})
    assert r.status_code == 409 and "all-MiniLM-L6-v2" in r.text and "fake-embed" in r.text
    assert client.get("/v1/pools/p").json()["example_count"] == 3  # nothing was written
    assert client.post("/v1/select", json={"pool": "p", "question": "How many pens?",
                                           "weights": NO_LLM}).status_code == 200


def test_reembed_job_switches_the_pool(client, remote_client):
    client.post("/v1/pools", json={"name": "p", "domain": "math"})
    client.post("/v1/pools/p/examples", json={"examples": EXAMPLES})

    r = remote_client.post("/v1/pools/p/reembed")
    assert r.status_code == 202, r.text
    job = r.json()
    assert job["kind"] == "reembed" and r.headers["location"] == f"/v1/jobs/{job['id']}"
    # Until the job has run, the pool is still the old encoder's, whole.
    assert client.get("/v1/pools/p").json()["embedding_model"] == "all-MiniLM-L6-v2"
    run_jobs(remote_client.services)

    done = remote_client.get(f"/v1/jobs/{job['id']}").json()
    assert done["status"] == "succeeded", done
    assert done["progress"] == {"done": 3, "total": 3}
    assert done["result"] == {"pool": "p", "examples": 3, "model": "fake-embed", "dim": 8,
                              "previous_model": "all-MiniLM-L6-v2", "previous_dim": 384}
    pool = client.get("/v1/pools/p").json()
    assert (pool["embedding_model"], pool["embedding_dim"]) == ("fake-embed", 8)

    items = client.get("/v1/pools/p/examples", params={"include_embeddings": True}).json()["items"]
    by_question = {e["question"]: e for e in items}
    for spec in EXAMPLES:
        got = by_question[spec["question"]]["embedding"]
        assert got["model"] == "fake-embed" and got["dim"] == 8
        assert np.allclose(got["question"],
                           fake_vector(embedded_text(spec["question"], spec.get("passage")), 8),
                           atol=1e-6)
        assert np.allclose(got["answer"], fake_vector(spec["answer"], 8), atol=1e-6)

    ok = remote_client.post("/v1/select", json={"pool": "p", "question": "How many pens?",
                                                "weights": NO_LLM})
    assert ok.status_code == 200, ok.text
    assert len(ok.json()["examples"]) >= 1
    assert client.post("/v1/select", json={"pool": "p", "question": "How many pens?",
                                           "weights": NO_LLM}).status_code == 409
    # The new encoder now writes to the pool.
    assert remote_client.post("/v1/pools/p/examples", json={"examples": [
        {"question": "Another question?", "answer": "ans = 1"}]}).status_code == 201


def test_reembed_unknown_pool_is_404(remote_client):
    r = remote_client.post("/v1/pools/nope/reembed")
    assert r.status_code == 404 and "nope" in r.text
