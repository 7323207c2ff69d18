"""Example-side concepts for the concept metric: cos(embed(LLM concepts of the example's
answer), embed(LLM concepts of the test question)). Examples written without an LLM at hand
have none; `fill_example_concepts` asks the LLM (through its cache) for those and stores the
text and its embedding, bumping the pool version so cached pool matrices reload."""

from __future__ import annotations

from collections.abc import Callable

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from app.examples.pool_embedding import claim_for_write
from app.selection.features import FeatureSource
from app.store.models import Example, Pool
from app.store.vectors import to_blob


def fill_example_concepts(
    session: Session,
    pool_id: int,
    source: FeatureSource,
    embedder,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> int:
    """Concepts for every example of the pool that has none; returns how many were filled."""
    rows = session.execute(
        select(Example.id, Example.answer).where(Example.pool_id == pool_id, Example.concepts_embedding.is_(None))
        .order_by(Example.id)
    ).all()
    filled = 0
    texts: list[tuple[int, str]] = []
    for i, row in enumerate(rows, start=1):
        got = source.concepts(row.answer)
        if got.text:
            texts.append((row.id, got.text))
        if progress:
            progress(i, len(rows))
    if texts:
        claim_for_write(session, session.get(Pool, pool_id), embedder)
        vectors = embedder.encode([t for _, t in texts])
        for (example_id, text), vec in zip(texts, vectors):
            session.execute(update(Example).where(Example.id == example_id)
                            .values(concepts=text, concepts_embedding=to_blob(vec)))
            filled += 1
        session.execute(update(Pool).where(Pool.id == pool_id).values(version=Pool.version + 1))
    return filled
