"""Migration 0007_pool_embedding_model: pools written before it take their examples'
model and dimension; an empty pool stays NULL (both databases)."""

from __future__ import annotations

import numpy as np
import pytest
from alembic import command
from sqlalchemy import text

from app.store.db import make_engine
from app.store.migrate import alembic_config


@pytest.fixture(params=["sqlite", "postgresql"])
def fresh_url(request, tmp_path):
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'old.db'}"
        return
    from tests.conftest import _pg_database

    gen = _pg_database()
    yield next(gen)
    next(gen, None)


def test_existing_pools_take_their_examples_model(fresh_url):
    cfg = alembic_config(fresh_url)
    command.upgrade(cfg, "0004_workers")
    engine = make_engine(fresh_url)
    blob = np.zeros(16, dtype="<f4").tobytes()
    with engine.begin() as conn:
        conn.execute(text("INSERT INTO pools (id, name, domain, prompt_format, selection_params, "
                          "version) VALUES (1, 'full', 'math', 'pot', '{}', 0), "
                          "(2, 'empty', 'math', 'pot', '{}', 0)"))
        conn.execute(text(
            "INSERT INTO examples (pool_id, question, answer, metadata, origin, complexity, "
            "question_embedding, answer_embedding, embedding_model, content_hash) VALUES "
            "(1, 'q', 'a', '{}', 'seed', 0, :b, :b, 'old-model', 'h1')"), {"b": blob})
    command.upgrade(cfg, "head")
    with engine.connect() as conn:
        rows = dict((r.name, (r.embedding_model, r.embedding_dim)) for r in conn.execute(
            text("SELECT name, embedding_model, embedding_dim FROM pools")))
    engine.dispose()
    assert rows == {"full": ("old-model", 16), "empty": (None, None)}
    command.downgrade(cfg, "0004_workers")
