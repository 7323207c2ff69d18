"""POST /v1/select over HTTP, on SQLite and PostgreSQL, with the real embedder (and, in one
test, the real embedded LLM for the question's concepts and rough answer)."""

from __future__ import annotations

import json

import pytest

from tests.integration.selection.conftest import POT_PROMPTS

NO_LLM = {"concept": 0, "similarity": 0}


def load_pot_pool(client, name="pot"):
    r = client.post("/v1/pools", json={"name": name, "domain": "math"})
    assert r.status_code == 201, r.text
    seeds = [json.loads(line) for line in POT_PROMPTS.read_text().splitlines() if line.strip()]
    r = client.post(f"/v1/pools/{name}/examples",
                    json={"examples": [{"question": s["question"], "answer": s["answer"]} for s in seeds]})
    assert r.status_code == 201, r.text
    return seeds


def test_select_returns_examples_prompt_trace_and_metrics(client):
    seeds = load_pot_pool(client)
    question = "Tom has 5 boxes of 12 eggs and breaks 7. How many eggs are left?"
    r = client.post("/v1/select", json={"pool": "pot", "question": question, "weights": NO_LLM})
    assert r.status_code == 200, r.text
    body = r.json()
    assert 1 <= len(body["examples"]) <= 8
    assert [e["position"] for e in body["examples"]] == list(range(len(body["examples"])))
    assert set(body["examples"][0]["metrics"]) == {"relevance", "concept", "complexity", "similarity"}
    assert body["prompt"].endswith(f"Question: {question}\n# Python code, return ans\n")
    assert body["llm_calls"] == 0
    assert body["params"]["weights"]["concept"] == 0 and body["params"]["epsilon"] == 0.005
    assert body["trace"] and body["trace"][-1]["stop"] == body["stop_reason"]
    assert {e["question"] for e in body["examples"]} <= {s["question"] for s in seeds}

    exact = client.post("/v1/select", json={"pool": "pot", "question": question, "weights": NO_LLM,
                                            "exact_k": 3}).json()
    assert len(exact["examples"]) == 3
    fixed = client.post("/v1/select", json={"pool": "pot", "question": question, "strategy": "fixed"}).json()
    assert len(fixed["examples"]) == 9


def test_pool_selection_params_are_defaults_the_request_overrides(client):
    client.post("/v1/pools", json={"name": "tuned", "domain": "math",
                                   "selection_params": {"epsilon": 0.5, "max_examples": 2}})
    seeds = [json.loads(line) for line in POT_PROMPTS.read_text().splitlines() if line.strip()]
    client.post("/v1/pools/tuned/examples", json={"examples": [{"question": s["question"], "answer": s["answer"]}
                                                               for s in seeds]})
    body = client.post("/v1/select", json={"pool": "tuned", "question": "How many eggs?", "weights": NO_LLM}).json()
    assert body["params"]["epsilon"] == 0.5 and body["params"]["max_examples"] == 2
    assert len(body["examples"]) <= 2
    body = client.post("/v1/select", json={"pool": "tuned", "question": "How many eggs?", "weights": NO_LLM,
                                           "max_examples": 5, "epsilon": 0}).json()
    assert body["params"]["max_examples"] == 5 and len(body["examples"]) == 5


@pytest.mark.parametrize("payload, field", [
    ({"pool": "pot", "question": "x", "weights": {"novelty": 1}}, "weights.novelty"),
    ({"pool": "pot", "question": "x", "epsilon": -1}, "epsilon"),
    ({"pool": "pot", "question": "   "}, "question"),
    ({"pool": "pot", "question": "x", "strategy": "best"}, "strategy"),
    ({"pool": "pot", "question": "x", "exact_k": 0}, "exact_k"),
])
def test_bad_requests_are_422_naming_the_field(client, payload, field):
    r = client.post("/v1/select", json=payload)
    assert r.status_code == 422, r.text
    assert field in r.text


def test_unknown_pool_is_404(client):
    r = client.post("/v1/select", json={"pool": "missing", "question": "2 + 2?"})
    assert r.status_code == 404 and "missing" in r.json()["detail"]


@pytest.mark.llm
def test_select_asks_the_llm_once_per_question(embedded_llm_env, settings, embedder):
    from fastapi.testclient import TestClient

    from app.main import create_app

    with TestClient(create_app(settings)) as client:
        load_pot_pool(client)
        question = "A shop sells 3 pens for $2. How much do 12 pens cost?"
        first = client.post("/v1/select", json={"pool": "pot", "question": question})
        assert first.status_code == 200, first.text
        body = first.json()
        assert body["llm_errors"] == []
        assert body["llm_calls"] in (1, 2)  # 2, or fewer when the LLM cache already had one
        assert body["rough_answer"]
        again = client.post("/v1/select", json={"pool": "pot", "question": question}).json()
        assert again["llm_calls"] == 0
        assert again["rough_answer"] == body["rough_answer"]


def test_the_encoder_has_run_once_before_the_first_request_is_accepted(settings, embedder):
    from fastapi.testclient import TestClient

    from app.main import create_app
    from app.services import build_services

    class Counting:
        name, dim, calls = embedder.name, embedder.dim, 0

        def encode(self, texts):
            self.calls += 1
            return embedder.encode(texts)

    counting = Counting()
    with build_services(settings, embedder=counting) as services:
        app = create_app(services=services)
        assert counting.calls == 0
        with TestClient(app) as client:  # startup has run, nothing was requested yet
            assert counting.calls == 1
            assert client.get("/readyz").status_code == 200
