"""pgvector's candidate query and the numpy pool matrix make the same selections.

One pool of 1,500 examples in clusters of near-duplicates, written through the example store
(so the pgvector column is filled by the write path), on SQLite and on PostgreSQL with pgvector
(pgserver); the same questions through both SelectionServices.

The HNSW index is approximate: at the default hnsw.ef_search (400) its top-40 here is the exact
one for every question below, also those far from every example (bench/selection.py reports the
recall at 100k; test_pgvector_recall.py on a pool of near-copy families).
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from sqlalchemy import text

from app.selection import SelectionService, StaticFeatures

pytestmark = [pytest.mark.pgvector]

DIM = 384
TOPICS = 150
PER_TOPIC = 10


class HashEmbedder:
    """Deterministic unit vectors: texts "topic T | rest" lie near topic T's direction, so a
    topic's examples are near-duplicates of each other (what Scheme 1 prunes)."""

    name = "hash-384"
    dim = DIM

    def _unit(self, seed_text: str) -> np.ndarray:
        seed = int.from_bytes(hashlib.sha256(seed_text.encode()).digest()[:8], "little")
        v = np.random.default_rng(seed).normal(size=DIM)
        return v / np.linalg.norm(v)

    def encode(self, texts: list[str]) -> np.ndarray:
        out = []
        for t in texts:
            head = t.split("|", 1)[0]
            v = self._unit(head) + 0.35 * self._unit(t)
            out.append(v / np.linalg.norm(v))
        return np.asarray(out, dtype=np.float32).reshape(len(texts), DIM)


def _fill(url: str, embedder: HashEmbedder):
    from app.examples import store as examples
    from app.examples.schemas import ExampleIn, PoolIn
    from app.store.db import make_engine, make_sessionmaker
    from app.store.migrate import upgrade

    upgrade(url)
    engine = make_engine(url)
    sessions = make_sessionmaker(engine)
    items = [ExampleIn(question=f"topic {t} | question {i}",
                       answer="\n".join(f"x{k} = {t} * {k}" for k in range(1 + (t + i) % 7)) + "\nans = x0")
             for t in range(TOPICS) for i in range(PER_TOPIC)]
    with sessions() as session:
        pool = examples.create_pool(session, PoolIn(name="clusters", domain="math"))
        for start in range(0, len(items), 500):
            examples.add_examples(session, pool, items[start:start + 500], embedder)
        session.commit()
    return engine, sessions


@pytest.fixture(scope="module")
def two_backends(tmp_path_factory, pgvector_server):
    from tests.conftest import fresh_pg_database

    embedder = HashEmbedder()
    pg_url, drop = fresh_pg_database(pgvector_server)
    sqlite_url = f"sqlite:///{tmp_path_factory.mktemp('pgv') / 'numpy.db'}"
    engines = []
    try:
        pg_engine, pg_sessions = _fill(pg_url, embedder)
        with pg_engine.begin() as conn:  # fresh statistics: the planner then takes the index
            conn.execute(text("ANALYZE examples"))
        lite_engine, lite_sessions = _fill(sqlite_url, embedder)
        engines = [pg_engine, lite_engine]
        yield embedder, pg_sessions, lite_sessions
    finally:
        for engine in engines:
            engine.dispose()
        drop()


def _features() -> StaticFeatures:
    # LLM stand-ins that embed near a topic, so the similarity metric matters too
    return StaticFeatures(default_concepts=lambda q: "topic 3 | concepts",
                          default_rough_answer=lambda q: f"topic {len(q) % TOPICS} | rough")


QUESTIONS = [f"topic {t} | new question {j}" for t in (0, 7, 42, 99, 149) for j in range(4)] + [
    "topic 500 | a topic no example has", "topic 12 | question 3"]


def test_every_example_is_indexed_and_the_candidate_query_walks_the_hnsw_index(two_backends):
    from app.store import pgvector

    embedder, pg_sessions, _ = two_backends
    with pg_sessions() as s:
        counts = s.execute(text("SELECT count(*), count(question_vector) FROM examples")).one()
        params = {"pool": 1, "q": embedder.encode(["topic 5 | q"])[0], "k": 40}
        plan = "\n".join(s.execute(pgvector.nearest_statement(DIM, "EXPLAIN "), params).scalars())
        ids = pgvector.nearest_ids(s, 1, params["q"], 40, ef_search=100)
    assert counts == (TOPICS * PER_TOPIC, TOPICS * PER_TOPIC)
    assert "ix_examples_question_vector_hnsw" in plan, plan
    assert len(ids) == 40 == len(set(ids))


def test_pool_stats_come_from_indexes_not_the_pools_rows(two_backends):
    from app.store import pgvector

    _, pg_sessions, _ = two_backends
    with pg_sessions() as s:
        complexity = s.execute(text("SELECT min(complexity), max(complexity) FROM examples")).one()
        assert pgvector.pool_stats(s, 1) == (TOPICS * PER_TOPIC, True, *complexity)
        s.execute(text("SET LOCAL enable_seqscan = off"))  # at 1,500 rows a scan may be cheaper
        plan = "\n".join(s.execute(text("EXPLAIN " + pgvector.POOL_STATS), {"pool": 1}).scalars())
    assert "Seq Scan" not in plan and "Bitmap Heap Scan" not in plan, plan
    assert "ix_examples_pool_unindexed" in plan and "ix_examples_pool_complexity" in plan, plan


def test_more_candidates_than_one_index_scan_returns_come_from_the_exact_scan(two_backends):
    from app.store import pgvector
    from app.store.vectors import from_blob

    embedder, pg_sessions, _ = two_backends
    q = embedder.encode(["topic 5 | q"])[0]
    with pg_sessions() as s:
        rows = s.execute(text("SELECT id, question_embedding FROM examples WHERE pool_id = 1 "
                              "ORDER BY id")).all()
        k = pgvector.MAX_EF_SEARCH + 200
        ids = pgvector.nearest_ids(s, 1, q, k, ef_search=5000)  # no error past pgvector's bound
        s.rollback()
        assert len(pgvector.nearest_ids(s, 1, q, 40, ef_search=5000)) == 40
    relevance = {r.id: float(from_blob(r.question_embedding) @ q) for r in rows}
    exact = sorted(relevance, key=lambda i: -relevance[i])[:k]
    assert len(ids) == k == len(set(ids))
    assert [relevance[i] for i in ids] == pytest.approx([relevance[i] for i in exact], abs=1e-5)


@pytest.mark.parametrize("strategy", ["scheme1", "top_k", "mmr"])
def test_pgvector_and_numpy_select_the_same_examples(two_backends, strategy):
    embedder, pg_sessions, lite_sessions = two_backends
    on_pg = SelectionService(pg_sessions, embedder, _features())
    on_numpy = SelectionService(lite_sessions, embedder, _features())
    pruned = 0
    for question in QUESTIONS:
        a = on_pg.select("clusters", question, strategy=strategy)
        b = on_numpy.select("clusters", question, strategy=strategy)
        assert [e.id for e in a.examples] == [e.id for e in b.examples], question
        assert [e.score for e in a.examples] == pytest.approx([e.score for e in b.examples], abs=1e-5)
        for x, y in zip(a.examples, b.examples):
            assert x.metrics == pytest.approx(y.metrics, abs=1e-5)
        assert a.stop_reason == b.stop_reason and a.candidates == b.candidates
        pruned += sum(1 for s in a.trace if s.pruned is not None)
    assert on_pg.matrix_cache.loads == 0, "the pgvector path read the whole pool"
    assert on_numpy.matrix_cache.loads == 1
    if strategy == "scheme1":
        assert pruned > 0, "no near-duplicate was ever pruned: the pool does not test Scheme 1"


def test_the_numpy_path_still_serves_a_pgvector_database_when_switched_off(two_backends):
    embedder, pg_sessions, lite_sessions = two_backends
    off = SelectionService(pg_sessions, embedder, _features(), vector_search=False)
    on_numpy = SelectionService(lite_sessions, embedder, _features())
    for question in QUESTIONS[:5]:
        assert ([e.id for e in off.select("clusters", question).examples]
                == [e.id for e in on_numpy.select("clusters", question).examples])
    assert off.matrix_cache.loads == 1
