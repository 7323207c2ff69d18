"""Two API processes on one database: a pool changed through one is seen by the very next
/v1/select to the other (no per-process state goes stale). On SQLite, PostgreSQL, and
PostgreSQL with pgvector (where the other process holds no pool matrix at all)."""

from __future__ import annotations

import json

import pytest
from fastapi.testclient import TestClient

from app.config import Settings
from tests.integration.selection.conftest import POT_PROMPTS

NO_LLM = {"concept": 0, "similarity": 0}
COWS = "A farmer has 12 cows and buys 5 more. How many cows does he have?"


def _select_ids(client, question: str, pool: str = "shared") -> list[int]:
    r = client.post("/v1/select", json={"pool": pool, "question": question, "weights": NO_LLM})
    assert r.status_code == 200, r.text
    return [e["id"] for e in r.json()["examples"]]


def _two_replicas_see_each_others_writes(url: str) -> None:
    from app.main import create_app

    seeds = [json.loads(line) for line in POT_PROMPTS.read_text().splitlines() if line.strip()]
    settings = Settings(database={"url": url}, llm={"start": "lazy"})
    with TestClient(create_app(settings)) as a, TestClient(create_app(settings)) as b:
        assert a.post("/v1/pools", json={"name": "shared", "domain": "math"}).status_code == 201
        r = a.post("/v1/pools/shared/examples", json={"examples": [
            {"question": s["question"], "answer": s["answer"]} for s in seeds]})
        assert r.status_code == 201, r.text
        before = _select_ids(b, COWS)  # b now holds whatever it caches for the pool

        r = a.post("/v1/pools/shared/examples", json={"examples": [
            {"question": COWS, "answer": "cows = 12\nbought = 5\nans = cows + bought"}]})
        new_id = r.json()["created"][0]["id"]
        assert new_id not in before
        assert _select_ids(b, COWS)[-1] == new_id  # best_last: the copy is the best match

        assert a.delete(f"/v1/pools/shared/examples/{new_id}").status_code == 204
        assert new_id not in _select_ids(b, COWS)

        # the pool dropped and made again under the same name, with other examples
        assert a.delete("/v1/pools/shared").status_code == 204
        assert a.post("/v1/pools", json={"name": "shared", "domain": "math"}).status_code == 201
        r = a.post("/v1/pools/shared/examples", json={"examples": [
            {"question": COWS, "answer": "ans = 12 + 5"}]})
        assert r.status_code == 201, r.text
        ids = _select_ids(b, COWS)
        listed = [e["id"] for e in a.get("/v1/pools/shared/examples").json()["items"]]
        assert ids == listed and len(ids) == 1


def test_a_pool_changed_through_one_replica_is_seen_by_the_next_request_to_another(settings, embedder):
    _two_replicas_see_each_others_writes(settings.database.url)


@pytest.mark.pgvector
def test_replicas_on_pgvector_see_each_others_writes(pgvector_server, embedder):
    from app.store.migrate import upgrade
    from tests.conftest import fresh_pg_database

    url, drop = fresh_pg_database(pgvector_server)
    try:
        upgrade(url)
        _two_replicas_see_each_others_writes(url)
    finally:
        drop()
