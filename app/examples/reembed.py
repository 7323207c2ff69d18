"""Rebuild a pool's vectors with the service's encoder (job kind ``reembed``).

Payload ``{"pool": name}``; progress ``{done, total}``; result ``{pool, examples, model, dim,
previous_model, previous_dim}``.

The pool is never half old, half new: new vectors are computed into a scratch file first (the
pool keeps serving its old ones meanwhile), then one transaction writes them all, encodes any
example added since the snapshot, records the new model and dimension on the pool and bumps its
version (so every process's cached matrix reloads). Readers see the old pool or the new one. A
cancelled or failed attempt has written nothing; a retry starts over.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from sqlalchemy import bindparam, select, update
from sqlalchemy.orm import Session

from app.core.texts import embedded_text
from app.examples.store import get_pool
from app.jobs.registry import JobContext
from app.store.models import Example, Pool
from app.store.pgvector import write_question_vectors
from app.store.vectors import to_blob

if TYPE_CHECKING:
    from app.protocols import Encoder

REEMBED_KIND = "reembed"
CHUNK = 256  # examples per encoder call (question, answer and concepts texts together)


def _encode_rows(embedder: Encoder, rows: list[Any]) -> tuple[np.ndarray, np.ndarray, list]:
    """(question vectors, answer vectors, concept vectors or None per row), one encode call."""
    texts = [embedded_text(r.question, r.passage) for r in rows] + [r.answer for r in rows]
    with_concepts = [i for i, r in enumerate(rows) if r.concepts]
    texts += [rows[i].concepts for i in with_concepts]
    vectors = embedder.encode(texts)
    n = len(rows)
    concepts: list = [None] * n
    for k, i in enumerate(with_concepts):
        concepts[i] = vectors[2 * n + k]
    return vectors[:n], vectors[n:2 * n], concepts


_COLUMNS = (Example.id, Example.question, Example.passage, Example.answer, Example.concepts)


def reembed_pool(sessions: Any, pool_name: str, embedder: Encoder, *, progress=None,
                 checkpoint=None) -> dict[str, Any]:
    """Recompute every example's vectors of `pool_name` with `embedder`, then switch at once."""
    with sessions() as session:
        pool = get_pool(session, pool_name)
        pool_id, previous = pool.id, (pool.embedding_model, pool.embedding_dim)
        ids = list(session.scalars(select(Example.id).where(Example.pool_id == pool_id)
                                   .order_by(Example.id)))
    total, dim = len(ids), int(embedder.dim)
    report = progress or (lambda _p: None)
    report({"done": 0, "total": total})
    with tempfile.TemporaryDirectory(prefix="exemplar-reembed-") as tmp:
        # Disk, not memory: 100k examples are ~460 MB of float32 vectors.
        q = np.lib.format.open_memmap(Path(tmp) / "q.npy", "w+", np.float32, (max(total, 1), dim))
        a = np.lib.format.open_memmap(Path(tmp) / "a.npy", "w+", np.float32, (max(total, 1), dim))
        c = np.lib.format.open_memmap(Path(tmp) / "c.npy", "w+", np.float32, (max(total, 1), dim))
        has_c = np.zeros(max(total, 1), dtype=bool)
        position = {eid: i for i, eid in enumerate(ids)}
        for start in range(0, total, CHUNK):
            if checkpoint:
                checkpoint()
            chunk = ids[start:start + CHUNK]
            with sessions() as session:
                rows = session.execute(select(*_COLUMNS).where(Example.id.in_(chunk))).all()
            rows.sort(key=lambda r: position[r.id])
            qv, av, cv = _encode_rows(embedder, rows)
            for r, qi, ai, ci in zip(rows, qv, av, cv):
                i = position[r.id]
                q[i], a[i] = qi, ai
                if ci is not None:
                    c[i], has_c[i] = ci, True
            report({"done": min(start + CHUNK, total), "total": total})
        if checkpoint:
            checkpoint()
        with sessions() as session, session.begin():
            _switch(session, pool_id, embedder, ids, q, a, c, has_c)
    return {"pool": pool_name, "examples": total, "model": embedder.name, "dim": dim,
            "previous_model": previous[0], "previous_dim": previous[1]}


def _switch(session: Session, pool_id: int, embedder: Encoder, ids: list[int], q, a, c, has_c) -> None:
    """The one transaction: every vector, the examples added since, the pool's model."""
    session.execute(select(Pool.id).where(Pool.id == pool_id).with_for_update())
    stmt = (update(Example.__table__).where(Example.__table__.c.id == bindparam("eid"))
            .values(question_embedding=bindparam("q"), answer_embedding=bindparam("a"),
                    concepts_embedding=bindparam("c"), embedding_model=bindparam("m")))
    name = embedder.name
    for start in range(0, len(ids), CHUNK):
        session.execute(stmt, [
            {"eid": eid, "q": to_blob(q[i]), "a": to_blob(a[i]),
             "c": to_blob(c[i]) if has_c[i] else None, "m": name}
            for i, eid in enumerate(ids[start:start + CHUNK], start=start)])
        # pgvector's column (where there is one of this dimension) follows the blobs
        write_question_vectors(session, ids[start:start + CHUNK],
                               np.asarray(q[start:start + CHUNK], dtype=np.float32))
    # Ids only grow, so what was written since the snapshot is above its last id.
    late = session.execute(select(*_COLUMNS).where(
        Example.pool_id == pool_id, Example.id > (ids[-1] if ids else 0)).order_by(Example.id)).all()
    for start in range(0, len(late), CHUNK):
        rows = late[start:start + CHUNK]
        qv, av, cv = _encode_rows(embedder, rows)
        session.execute(stmt, [
            {"eid": r.id, "q": to_blob(qi), "a": to_blob(ai),
             "c": to_blob(ci) if ci is not None else None, "m": name}
            for r, qi, ai, ci in zip(rows, qv, av, cv)])
        write_question_vectors(session, [r.id for r in rows], np.asarray(qv, dtype=np.float32))
    session.execute(update(Pool).where(Pool.id == pool_id).values(
        embedding_model=name, embedding_dim=int(embedder.dim), version=Pool.version + 1))


def run_reembed_job(ctx: JobContext) -> dict[str, Any]:
    services = ctx.services
    return reembed_pool(services.sessions, ctx.payload["pool"], services.embedder,
                        progress=ctx.report_progress, checkpoint=ctx.raise_if_cancelled)


def submit_reembed(session: Session, queue: Any, pool_name: str, *, max_attempts: int = 3) -> str:
    """Queue a reembed of an existing pool (404 for an unknown one); the job's id."""
    get_pool(session, pool_name)
    return queue.enqueue(REEMBED_KIND, {"pool": pool_name}, max_attempts=max_attempts)
