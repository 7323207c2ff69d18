"""The HNSW index as the migration builds it, queried as the service queries it, finds the exact
top 32 on a pool of near-copy families (PostgreSQL with pgvector, pgserver).

200 families of 50 near-copies (cosine ~0.86 within a family, ~0.39 across), queries nearer the
families' common direction than any family (best cosine ~0.45): the shape of a pool of augmented
examples and fresh questions. With pgvector's default index (m 16, ef_construction 64) and
ef_search 200 the candidates missed whole families here (mean recall 0.93, worst 0.31; at
ef_search 400, 0.994 and 0.91); with the migration's index and the default ef_search, 1.0.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from sqlalchemy import insert, text

from app.config import Settings
from app.selection.selector import SelectionService, candidate_count, params_from_settings
from app.store import pgvector
from app.store.models import Example, Pool
from app.store.vectors import to_blob

pytestmark = [pytest.mark.pgvector]

DIM, FAMILIES, COPIES, QUERIES = 384, 200, 50, 100


def _families(rng) -> tuple[np.ndarray, np.ndarray]:
    common = rng.normal(size=DIM)
    common /= np.linalg.norm(common)
    heads = common + 1.2 * rng.normal(size=(FAMILIES, DIM)) / np.sqrt(DIM)
    heads /= np.linalg.norm(heads, axis=1, keepdims=True)
    rows = np.repeat(heads, COPIES, axis=0) + 0.4 * rng.normal(size=(FAMILIES * COPIES, DIM)) / np.sqrt(DIM)
    queries = common + 1.56 * rng.normal(size=(QUERIES, DIM)) / np.sqrt(DIM)
    unit = lambda m: (m / np.linalg.norm(m, axis=1, keepdims=True)).astype(np.float32)  # noqa: E731
    return unit(rows), unit(queries)


@pytest.fixture(scope="module")
def near_copies(pgvector_server):
    from app.store.db import make_engine, make_sessionmaker
    from app.store.migrate import upgrade
    from tests.conftest import fresh_pg_database

    url, drop = fresh_pg_database(pgvector_server)
    engine = None
    try:
        upgrade(url)
        engine = make_engine(url)
        rows, queries = _families(np.random.default_rng(0))
        with make_sessionmaker(engine)() as s:
            pool = Pool(name="copies", domain="math", prompt_format="pot", selection_params={}, version=1)
            s.add(pool)
            s.flush()
            s.execute(insert(Example), [
                {"pool_id": pool.id, "question": f"q{i}", "answer": "ans = 1", "complexity": 0,
                 "origin": "seed", "meta": {}, "question_embedding": to_blob(v),
                 "answer_embedding": to_blob(v), "embedding_model": "synthetic",
                 "content_hash": hashlib.sha256(str(i).encode()).hexdigest()}
                for i, v in enumerate(rows)])
            s.commit()
            pool_id = pool.id
        with engine.begin() as conn:  # one build over every row, as `exemplar migrate` does
            conn.execute(text(f"DROP INDEX {pgvector.INDEX}"))
            pgvector.backfill(conn, DIM)
            pgvector.create_index(conn)
        with engine.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
            conn.execute(text("ANALYZE examples"))
        yield make_sessionmaker(engine), pool_id, rows, queries
    finally:
        if engine is not None:
            engine.dispose()
        drop()


def test_the_index_has_the_build_parameters(near_copies):
    sessions, *_ = near_copies
    with sessions() as s:
        assert pgvector.index_options(s.connection()) == {
            "m": str(pgvector.HNSW_M), "ef_construction": str(pgvector.HNSW_EF_CONSTRUCTION)}


def test_the_candidates_hold_the_exact_top_k(near_copies):
    sessions, pool_id, rows, queries = near_copies
    k = candidate_count(params_from_settings(Settings()))
    fetch = k + max(8, k // 4)  # as SelectionService.candidate_matrix fetches
    ef_search = Settings().selection.hnsw_ef_search
    assert SelectionService(sessions, None).hnsw_ef_search == ef_search
    recalls = []
    with sessions() as s:
        ids = np.array(s.scalars(text("SELECT id FROM examples WHERE pool_id = :p ORDER BY id"),
                                 {"p": pool_id}).all())
        for q in queries:
            exact = set(ids[np.argsort(-(rows @ q), kind="stable")[:k]].tolist())
            got = pgvector.nearest_ids(s, pool_id, q, fetch, ef_search=ef_search)
            s.rollback()
            recalls.append(len(exact & set(got)) / k)
    assert np.mean(recalls) >= 0.995 and np.min(recalls) >= 0.9, (np.mean(recalls), np.min(recalls))
