"""POST /v1/select:batch: many questions in one request, each answered as /v1/select would
answer it, with one encoder call for all of them."""

from __future__ import annotations

import json

import numpy as np

from app.config import PROJECT_ROOT
from app.selection.batch import MAX_BATCH_QUESTIONS, BatchQuestion, select_batch
from app.selection.selector import SelectionService

SEEDS = PROJECT_ROOT / "app" / "seeds" / "math.jsonl"
NO_LLM = {"concept": 0, "similarity": 0}


def load_pot_pool(client, name: str = "pot") -> None:
    assert client.post("/v1/pools", json={"name": name, "domain": "math"}).status_code == 201
    seeds = [json.loads(line) for line in SEEDS.read_text().splitlines() if line.strip()]
    r = client.post(f"/v1/pools/{name}/examples", json={"examples": [
        {"question": s["question"], "answer": s["answer"]} for s in seeds]})
    assert r.status_code == 201, r.text

QUESTIONS = ["Tom has 5 boxes of 12 eggs and breaks 7. How many eggs are left?",
             "A train goes 60 miles an hour for 3 hours. How far does it go?",
             "Sara buys 4 pens at $2 each and pays with a $20 bill. What is her change?"]


def _same(batch: dict, single: dict) -> None:
    assert [e["id"] for e in batch["examples"]] == [e["id"] for e in single["examples"]]
    assert batch["prompt"] == single["prompt"] and batch["stop_reason"] == single["stop_reason"]
    assert [e["metrics"] for e in batch["examples"]] == [e["metrics"] for e in single["examples"]]


def test_batch_answers_each_question_as_select_does(client):
    load_pot_pool(client)
    for strategy, knobs in (("scheme1", {"weights": NO_LLM}), ("top_k", {}), ("mmr", {"max_examples": 3})):
        r = client.post("/v1/select:batch", json={
            "pool": "pot", "strategy": strategy, **knobs,
            "questions": [{"question": q} for q in QUESTIONS] + [
                {"question": "How many are left?", "passage": "Ann has 9 apples and eats 4."}]})
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["pool"] == "pot" and body["strategy"] == strategy
        assert len(body["results"]) == len(QUESTIONS) + 1
        for q, result in zip(QUESTIONS, body["results"]):
            single = client.post("/v1/select", json={"pool": "pot", "question": q,
                                                     "strategy": strategy, **knobs})
            assert single.status_code == 200
            _same(result, single.json())
            assert result["prompt"].endswith(f"Question: {q}\n# Python code, return ans\n")
        with_passage = client.post("/v1/select", json={
            "pool": "pot", "question": "How many are left?", "passage": "Ann has 9 apples and eats 4.",
            "strategy": strategy, **knobs}).json()
        _same(body["results"][-1], with_passage)
    # every question of the last batch was cached by the singles: no encoder call at all
    again = client.post("/v1/select:batch", json={"pool": "pot", "strategy": "mmr", "max_examples": 3,
                                                  "questions": [{"question": q} for q in QUESTIONS]})
    assert again.json()["embedding_calls"] == 0


def test_batch_errors_are_the_contract(client):
    load_pot_pool(client)
    empty = client.post("/v1/select:batch", json={"pool": "pot", "questions": []})
    assert empty.status_code == 422 and empty.json()["field"] == "questions"
    too_many = client.post("/v1/select:batch", json={
        "pool": "pot", "questions": [{"question": f"q {i}?"} for i in range(MAX_BATCH_QUESTIONS + 1)]})
    assert too_many.status_code == 422 and too_many.json()["field"] == "questions"
    blank = client.post("/v1/select:batch", json={"pool": "pot", "questions": [{"question": "  "}]})
    assert blank.status_code == 422 and blank.json()["field"] == "questions.0.question"
    missing = client.post("/v1/select:batch", json={"pool": "nope", "questions": [{"question": "q?"}]})
    assert missing.status_code == 404 and missing.json()["field"] == "pool"


class CountingEmbedder:
    """The real encoder, counting its calls."""

    def __init__(self, embedder) -> None:
        self.inner = embedder
        self.name = embedder.name
        self.calls: list[int] = []

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def encode(self, texts: list[str]) -> np.ndarray:
        self.calls.append(len(texts))
        return self.inner.encode(texts)


def test_one_encoder_call_for_the_whole_batch(services, client, embedder):
    load_pot_pool(client)
    counting = CountingEmbedder(embedder)
    service = SelectionService(services.sessions, counting)
    questions = [BatchQuestion(question=q) for q in QUESTIONS * 2]  # a repeat is encoded once
    out = select_batch(service, "pot", questions, overrides={"weights": NO_LLM}, strategy="scheme1")
    assert counting.calls == [len(QUESTIONS)] and out.embedding_calls == 1
    assert [r.examples for r in out.results[:3]] == [r.examples for r in out.results[3:]]
    singles = [service.select("pot", q, overrides={"weights": NO_LLM}) for q in QUESTIONS]
    assert counting.calls == [len(QUESTIONS)]  # the batch's features served the single calls too
    assert [[e.id for e in s.examples] for s in singles] == [[e.id for e in r.examples]
                                                             for r in out.results[:3]]
