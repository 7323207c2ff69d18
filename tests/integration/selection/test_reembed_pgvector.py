"""A reembed keeps pgvector's column in step with the blobs (PostgreSQL with pgvector, pgserver).

Two pools written by one encoder; pool "a" is reembedded, pool "b" is left alone. With an
encoder of the column's dimension the column gets the new vectors and /v1/select keeps using
the index; with another dimension the pool's rows get NULL there (the old model's vectors must
not rank the new query) and the pool is selected in numpy, with the numpy path's result.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from sqlalchemy import text

from app.examples import store as examples
from app.examples.reembed import reembed_pool
from app.examples.schemas import ExampleIn, PoolIn
from app.selection import SelectionService
from app.store.pgvector import vector_type
from app.store.vectors import from_blob

pytestmark = [pytest.mark.pgvector]

TOPICS, PER_TOPIC = 30, 8


class TopicEmbedder:
    """Deterministic unit vectors; "topic T | rest" lies near topic T's direction. `salt` makes
    another model of the same dimension."""

    def __init__(self, name: str, dim: int, salt: str = "") -> None:
        self.name, self.dim, self.salt = name, dim, salt

    def _unit(self, seed_text: str) -> np.ndarray:
        digest = hashlib.sha256((self.salt + seed_text).encode()).digest()
        v = np.random.default_rng(int.from_bytes(digest[:8], "little")).normal(size=self.dim)
        return v / np.linalg.norm(v)

    def encode(self, texts: list[str]) -> np.ndarray:
        out = []
        for t in texts:
            v = self._unit(t.split("|", 1)[0]) + 0.35 * self._unit(t)
            out.append(v / np.linalg.norm(v))
        return np.asarray(out, dtype=np.float32).reshape(len(texts), self.dim)


FIRST = TopicEmbedder("topic-384", 384)
QUESTIONS = [f"topic {t} | new question {j}" for t in (0, 3, 17, 29) for j in range(3)]


def _items(pool: str, start: int = 0, n: int = TOPICS * PER_TOPIC) -> list[ExampleIn]:
    return [ExampleIn(question=f"topic {i % TOPICS} | {pool} question {i}",
                      answer="\n".join(f"x{k} = {i} * {k}" for k in range(1 + i % 5)) + "\nans = x0")
            for i in range(start, start + n)]


@pytest.fixture
def two_pools(pgvector_server):
    """sessionmaker of a fresh pgvector database with pools "a" and "b" written by FIRST."""
    from app.store.db import make_engine, make_sessionmaker
    from app.store.migrate import upgrade
    from tests.conftest import fresh_pg_database

    url, drop = fresh_pg_database(pgvector_server)
    engine = None
    try:
        upgrade(url)
        engine = make_engine(url)
        sessions = make_sessionmaker(engine)
        with sessions() as session:
            for name in ("a", "b"):
                pool = examples.create_pool(session, PoolIn(name=name, domain="math"))
                examples.add_examples(session, pool, _items(name), FIRST)
            session.commit()
        yield sessions
    finally:
        if engine is not None:
            engine.dispose()
        drop()


def _column(sessions, pool: str, dim: int = 384) -> dict[int, tuple[np.ndarray | None, np.ndarray]]:
    """{example id: (pgvector column or None, blob)} of a pool."""
    stmt = text("SELECT e.id, e.question_vector, e.question_embedding FROM examples e "
                "JOIN pools p ON p.id = e.pool_id WHERE p.name = :pool ORDER BY e.id").columns(
        question_vector=vector_type(dim))
    with sessions() as session:
        return {r.id: (None if r.question_vector is None else np.asarray(r.question_vector, dtype=np.float32),
                       from_blob(r.question_embedding))
                for r in session.execute(stmt, {"pool": pool})}


def _selections(service: SelectionService, pool: str) -> list[list[int]]:
    return [[e.id for e in service.select(pool, q, strategy=s).examples]
            for q in QUESTIONS for s in ("scheme1", "top_k")]


def test_same_dimension_reembed_rewrites_the_column(two_pools):
    sessions = two_pools
    before = _column(sessions, "a")
    other = TopicEmbedder("topic-384-b", 384, salt="b:")
    reembed_pool(sessions, "a", other)

    after = _column(sessions, "a")
    assert after.keys() == before.keys()
    for eid, (vec, blob) in after.items():
        assert vec is not None
        np.testing.assert_array_equal(vec, blob)
        assert not np.allclose(vec, before[eid][0], atol=1e-3), "the old model's vector is still there"
    assert all(vec is not None and np.array_equal(vec, blob) for vec, blob in _column(sessions, "b").values())

    on_pg = SelectionService(sessions, other)
    on_numpy = SelectionService(sessions, other, vector_search=False)
    assert _selections(on_pg, "a") == _selections(on_numpy, "a")
    assert on_pg.matrix_cache.loads == 0, "a fully indexed pool was read whole"


def test_other_dimension_reembed_nulls_the_column_and_selects_in_numpy(two_pools):
    sessions = two_pools
    small = TopicEmbedder("topic-64", 64)
    reembed_pool(sessions, "a", small)

    after = _column(sessions, "a")
    assert len(after) == TOPICS * PER_TOPIC
    assert all(vec is None and blob.shape == (64,) for vec, blob in after.values())
    assert all(vec is not None for vec, _ in _column(sessions, "b").values())

    on_pg = SelectionService(sessions, small)
    on_numpy = SelectionService(sessions, small, vector_search=False)
    assert _selections(on_pg, "a") == _selections(on_numpy, "a")
    assert on_pg.matrix_cache.loads == 1, "the pool was not selected in numpy"
    # The untouched pool still takes its candidates from the index.
    first = SelectionService(sessions, FIRST)
    first.select("b", QUESTIONS[0])
    assert first.matrix_cache.loads == 0

    # New examples of the reembedded pool are the small model's: NULL in the column too.
    with sessions() as session:
        added = examples.add_examples(session, examples.get_pool(session, "a"),
                                      _items("a", start=10_000, n=5), small)
        session.commit()
    now = _column(sessions, "a")
    assert all(now[r.id][0] is None for r in added.created)


def test_a_pool_with_one_unindexed_row_is_selected_in_numpy(two_pools):
    sessions = two_pools
    with sessions() as session:
        victim = session.execute(text(
            "SELECT e.id FROM examples e JOIN pools p ON p.id = e.pool_id WHERE p.name = 'b' "
            "ORDER BY e.id LIMIT 1")).scalar_one()
        session.execute(text("UPDATE examples SET question_vector = NULL WHERE id = :id"), {"id": victim})
        session.commit()
    on_pg = SelectionService(sessions, FIRST)
    on_numpy = SelectionService(sessions, FIRST, vector_search=False)
    assert _selections(on_pg, "b") == _selections(on_numpy, "b")
    assert on_pg.matrix_cache.loads == 1
    on_pg.select("a", QUESTIONS[0])
    assert on_pg.matrix_cache.loads == 1, "pool a is fully indexed and should not be read whole"
