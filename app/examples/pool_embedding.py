"""A pool's vectors are made by one encoder: the pool records its name and dimension, and a
write or a selection with another encoder is refused (409) until `exemplar reembed` rebuilds
the vectors (app/examples/reembed.py). Cosines between two models' vectors mean nothing, so a
mixed pool would select silently wrong examples."""

from __future__ import annotations

from typing import TYPE_CHECKING

from sqlalchemy import update
from sqlalchemy.orm import Session

from app.errors import Conflict
from app.store.models import Pool

if TYPE_CHECKING:
    from app.protocols import Encoder


def describe(model: str | None, dim: int | None) -> str:
    return f"{model!r} (dim {dim})"


def mismatch(pool_name: str, pool_model: str | None, pool_dim: int | None, embedder: Encoder,
             action: str) -> Conflict:
    return Conflict(
        f"pool {pool_name!r} holds vectors of {describe(pool_model, pool_dim)} but this service "
        f"embeds with {describe(embedder.name, embedder.dim)}; cannot {action}. Rebuild the "
        f"pool's vectors with `exemplar reembed --pool {pool_name}` (or POST /v1/pools/"
        f"{pool_name}/reembed), or configure the pool's model (EXEMPLAR_EMBEDDING_MODEL, "
        "EXEMPLAR_EMBEDDING_BASE_URL)", field="pool")


def matches(pool_model: str | None, pool_dim: int | None, embedder: Encoder) -> bool:
    """True when the pool has no vectors yet or they are the embedder's."""
    if pool_model is None:
        return True
    return pool_model == embedder.name and (pool_dim is None or pool_dim == embedder.dim)


def check_selectable(pool_name: str, pool_model: str | None, pool_dim: int | None,
                     embedder: Encoder) -> None:
    if not matches(pool_model, pool_dim, embedder):
        raise mismatch(pool_name, pool_model, pool_dim, embedder, "select from it")


def claim_for_write(session: Session, pool: Pool, embedder: Encoder) -> None:
    """Before vectors are written to `pool`: refuse another encoder's; a pool without a model
    yet takes this one (a conditional UPDATE, so two first writers with different encoders
    cannot both win)."""
    if pool.embedding_model is None:
        claimed = session.execute(
            update(Pool).where(Pool.id == pool.id, Pool.embedding_model.is_(None))
            .values(embedding_model=embedder.name, embedding_dim=int(embedder.dim))
            .execution_options(synchronize_session=False)).rowcount
        session.refresh(pool, ["embedding_model", "embedding_dim"])
        if claimed:
            return
    if not matches(pool.embedding_model, pool.embedding_dim, embedder):
        raise mismatch(pool.name, pool.embedding_model, pool.embedding_dim, embedder,
                       "write to it")
