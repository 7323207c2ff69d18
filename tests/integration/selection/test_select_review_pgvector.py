"""Review states on the pgvector path: a server on loopback over PostgreSQL with pgvector (every
example in the HNSW-indexed column, so /v1/select takes its candidates from the index), where a
pool that requires approval must not select pending or rejected examples, as on the numpy path
(tests/integration/api/test_review_api.py)."""

from __future__ import annotations

import httpx
import numpy as np
import pytest
from sqlalchemy import text

pytestmark = [pytest.mark.pgvector, pytest.mark.postgres]

QUESTIONS = [f"A shop sells {n} pens a day for {d} days. How many pens does it sell?"
             for n in range(3, 9) for d in (2, 5)]


@pytest.fixture(scope="module")
def pg_server(pgvector_server):
    from app.store.migrate import upgrade
    from tests.conftest import fresh_pg_database
    from tests.integration.api.serving import serve
    from tests.integration.ui.ui_servers import offline_env

    url, drop = fresh_pg_database(pgvector_server)
    try:
        upgrade(url)
        with serve(url, env=offline_env(url)) as server:
            server.db_url = url
            yield server
    finally:
        drop()


def test_pgvector_candidates_leave_out_pending_and_rejected_examples(pg_server):
    from app.store import pgvector
    from app.store.db import make_engine, make_sessionmaker

    http = httpx.Client(base_url=pg_server.base_url, timeout=120)
    assert http.post("/v1/pools", json={"name": "pens", "domain": "math",
                                        "require_approval": True}).status_code == 201
    seeds = [{"question": q, "answer": f"ans = {i} * 2"} for i, q in enumerate(QUESTIONS[:4])]
    augmented = [{"question": q, "answer": f"ans = {i} * 3", "origin": "augmented", "stage": 1,
                  "iteration": 0} for i, q in enumerate(QUESTIONS[4:])]
    r = http.post("/v1/pools/pens/examples", json={"examples": seeds + augmented})
    assert r.status_code == 201, r.text
    ids = [e["id"] for e in r.json()["created"]]
    seed_ids, aug_ids = ids[:4], ids[4:]

    engine = make_engine(pg_server.db_url)
    try:
        with make_sessionmaker(engine)() as s:
            total, indexed = s.execute(text("SELECT count(*), count(question_vector) FROM "
                                            "examples")).one()
            assert total == indexed == len(ids)  # the candidates come from the index
            pool_id = s.execute(text("SELECT id FROM pools WHERE name = 'pens'")).scalar()
        question = QUESTIONS[5]  # the nearest examples are augmented ones
        body = {"pool": "pens", "question": question, "strategy": "top_k", "max_examples": 6}
        chosen = [e["id"] for e in http.post("/v1/select", json=body).json()["examples"]]
        assert chosen and set(chosen) <= set(seed_ids)

        approved = aug_ids[:3]
        http.post("/v1/pools/pens/review", json={"ids": approved, "state": "approved"})
        http.post("/v1/pools/pens/review", json={"ids": [seed_ids[0]], "state": "rejected"})
        chosen = [e["id"] for e in http.post("/v1/select", json=body).json()["examples"]]
        assert set(chosen) <= set(seed_ids[1:] + approved) and set(approved) & set(chosen)

        # and at the query itself: the index walk keeps only the states asked for
        with make_sessionmaker(engine)() as s:
            vector = s.execute(text("SELECT question_embedding FROM examples WHERE id = :i"),
                               {"i": aug_ids[-1]}).scalar()
            q = np.frombuffer(vector, dtype=np.float32)
            everything = pgvector.nearest_ids(s, pool_id, q, len(ids), ef_search=400)
            allowed = pgvector.nearest_ids(s, pool_id, q, len(ids), ef_search=400,
                                           states=("seed", "approved"))
            assert set(everything) == set(ids) and everything[0] == aug_ids[-1]
            assert set(allowed) == set(seed_ids[1:] + approved)
            count, all_indexed, _, _ = pgvector.pool_stats(s, pool_id, ("seed", "approved"))
            assert (count, all_indexed) == (len(seed_ids) - 1 + len(approved), True)
    finally:
        engine.dispose()
