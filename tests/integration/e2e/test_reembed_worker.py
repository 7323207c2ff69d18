"""POST /v1/pools/{name}/reembed as deployed: the API served by uvicorn and a separate
`exemplar worker` process, both configured with a remote encoder (a fake /v1/embeddings
endpoint in this process). A pool another encoder wrote is switched by the worker, its progress
read through the API, and /v1/select afterwards answers with the new vectors (SQLite, and
PostgreSQL with pgvector: the column follows the reembed, or is NULL for another dimension)."""

from __future__ import annotations

import time

import httpx
import numpy as np
import pytest
from sqlalchemy import text

from app.config import Settings
from app.embedders.remote import RemoteEmbedder
from app.examples import store as examples
from app.examples.schemas import ExampleIn
from app.selection import SelectionService
from app.selection.schemas import SelectIn
from app.selection.selector import params_from_settings
from app.store.db import make_engine, make_sessionmaker
from app.store.migrate import upgrade
from app.store.pgvector import vector_type
from app.store.vectors import from_blob
from tests.embedding_fixtures import FakeEmbeddingsServer
from tests.integration.api.serving import serve
from tests.integration.ui.ui_servers import Worker

pytestmark = pytest.mark.e2e

NO_LLM = {"concept": 0, "similarity": 0}
EXAMPLES = [ExampleIn(question=q, answer=a) for q, a in [
    ("Tom has 3 apples and buys 4 more. How many apples?", "ans = 3 + 4"),
    ("A pen costs 2 dollars. What do 5 pens cost?", "ans = 2 * 5"),
    ("Sara read 12 pages and then 8. How many pages?", "a = 12\nans = a + 8"),
    ("A box holds 6 eggs. How many eggs are in 4 boxes?", "ans = 6 * 4"),
    ("Ben had 20 dollars and spent 7. How much is left?", "ans = 20 - 7"),
    ("A train goes 60 km an hour for 3 hours. How far?", "speed = 60\nans = speed * 3"),
]]
QUESTIONS = ["How many pens can 10 dollars buy?", "Ann has 5 apples and eats 2. How many are left?"]


@pytest.fixture(params=[
    ("sqlite", 8),
    pytest.param(("pgvector", 8), marks=pytest.mark.pgvector),
    pytest.param(("pgvector", 384), marks=pytest.mark.pgvector),
], ids=lambda p: f"{p[0]}-to-dim{p[1]}")
def database(request, tmp_path):
    """(migrated database URL, backend, the new encoder's dimension)."""
    backend, dim = request.param
    if backend == "sqlite":
        url, drop = f"sqlite:///{tmp_path / 'exemplar.db'}", (lambda: None)
    else:
        from tests.conftest import fresh_pg_database

        url, drop = fresh_pg_database(request.getfixturevalue("pgvector_server"))
    try:
        upgrade(url)
        yield url, backend, dim
    finally:
        drop()


def _question_vectors(engine, pool: str) -> list[tuple[np.ndarray | None, np.ndarray]]:
    """(pgvector column or None, blob) of each example of the pool."""
    column = "e.question_vector" if engine.dialect.name == "postgresql" else "NULL"
    stmt = text(f"SELECT {column} AS question_vector, e.question_embedding FROM examples e "
                "JOIN pools p ON p.id = e.pool_id WHERE p.name = :pool ORDER BY e.id").columns(
        question_vector=vector_type(384))
    with engine.connect() as conn:
        return [(None if r[0] is None else np.asarray(r[0], dtype=np.float32), from_blob(r[1]))
                for r in conn.execute(stmt, {"pool": pool})]


def test_a_worker_process_reembeds_the_pool_and_select_uses_the_new_vectors(database, tmp_path):
    url, backend, dim = database
    old_encoder = FakeEmbeddingsServer(dim=384, model="fake-old")
    new_encoder = FakeEmbeddingsServer(dim=dim, model="fake-new", slow_s=1.5)
    encoder_env = {"EXEMPLAR_EMBEDDING_BASE_URL": new_encoder.base_url,
                   "EXEMPLAR_EMBEDDING_MODEL": "fake-new", "EXEMPLAR_EMBEDDING_BACKOFF_S": "0.01"}
    engine = make_engine(url)
    worker = None
    try:
        with serve(url, env=encoder_env) as server, \
                httpx.Client(base_url=server.base_url, timeout=60) as http:
            assert http.post("/v1/pools", json={"name": "p", "domain": "math"}).status_code == 201
            # The pool's examples come from a deployment with the old encoder.
            with make_sessionmaker(engine)() as session:
                examples.add_examples(session, examples.get_pool(session, "p"), EXAMPLES,
                                      RemoteEmbedder(old_encoder.base_url, model="fake-old"))
                session.commit()
            if backend == "pgvector":
                assert all(v is not None for v, _ in _question_vectors(engine, "p"))
            refused = http.post("/v1/select", json={"pool": "p", "question": QUESTIONS[0]})
            assert refused.status_code == 409 and "fake-old" in refused.text

            worker = Worker(url, tmp_path / "worker.log", env=encoder_env)
            new_encoder.default = "slow"  # every encode takes 1.5 s: the job is seen running
            job = http.post("/v1/pools/p/reembed").json()
            assert job["kind"] == "reembed" and job["status"] == "queued"

            seen_running, deadline = None, time.monotonic() + 180
            while time.monotonic() < deadline:
                state = http.get(f"/v1/jobs/{job['id']}").json()
                if state["status"] == "running" and state["progress"]:
                    seen_running = seen_running or state["progress"]
                if state["status"] in ("succeeded", "failed", "cancelled"):
                    break
                assert worker.proc.poll() is None, worker.log_path.read_text()[-3000:]
                time.sleep(0.1)
            new_encoder.default = "ok"
            assert state["status"] == "succeeded", (state, worker.log_path.read_text()[-3000:])
            assert seen_running == {"done": 0, "total": len(EXAMPLES)}
            assert state["progress"] == {"done": len(EXAMPLES), "total": len(EXAMPLES)}
            assert state["result"] == {"pool": "p", "examples": len(EXAMPLES), "model": "fake-new",
                                       "dim": dim, "previous_model": "fake-old",
                                       "previous_dim": 384}
            with engine.connect() as conn:
                ran_by = conn.execute(text("SELECT worker_id FROM jobs WHERE id = :id"),
                                      {"id": job["id"]}).scalar_one()
            assert f":{worker.proc.pid}:" in ran_by, ran_by

            pool = http.get("/v1/pools/p").json()
            assert (pool["embedding_model"], pool["embedding_dim"]) == ("fake-new", dim)
            stored = _question_vectors(engine, "p")
            assert all(blob.shape == (dim,) for _, blob in stored)
            if backend == "pgvector" and dim == 384:
                assert all(v is not None and np.array_equal(v, blob) for v, blob in stored)
            elif backend == "pgvector":
                assert all(v is None for v, _ in stored)

            # The server's selections are those of the numpy path over the new vectors.
            settings = Settings(database={"url": url})
            expected = SelectionService(
                make_sessionmaker(engine), RemoteEmbedder(new_encoder.base_url, model="fake-new"),
                defaults=params_from_settings(settings), prompt_order=settings.selection.prompt_order,
                vector_search=False)
            for question in QUESTIONS:
                for strategy, weights in (("scheme1", NO_LLM), ("top_k", None)):
                    body = {"pool": "p", "question": question, "strategy": strategy,
                            **({"weights": weights} if weights else {})}
                    got = http.post("/v1/select", json=body)
                    assert got.status_code == 200, got.text
                    want = expected.select("p", question, strategy=strategy,
                                           overrides=SelectIn(**body).overrides())
                    assert [e["id"] for e in got.json()["examples"]] == [e.id for e in want.examples]
                    assert len(want.examples) >= 1
    finally:
        if worker is not None:
            worker.stop()
        engine.dispose()
        old_encoder.close()
        new_encoder.close()
