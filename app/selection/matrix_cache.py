"""A pool's examples as in-memory matrices, cached by pool version.

Selection needs every example's question, answer and concepts embeddings and its complexity as
contiguous float32 matrices. Reading 10k blobs from the database on every request would cost
far more than the selection itself, so a `PoolMatrix` is built once per (pool, version) and kept.
`pools.version` is bumped by every write to a pool's examples, so a request only reads that one
integer to know whether its matrix is still current (this works across replicas: each checks the
database, none needs to be told). Writers in this process may also call `invalidate(pool_id)`.
"""

from __future__ import annotations

import re
import threading
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.metrics import normalise_complexity
from app.store.models import Example
from app.store.vectors import DTYPE

_TOKEN_RE = re.compile(r"\w+|[^\w\s]")


def approx_tokens(text: str) -> int:
    """A tokenizer-free estimate of prompt tokens: words and punctuation marks.

    Close to BPE counts for code and English prose (identifiers split a little more in BPE,
    whitespace runs a little less); good enough for a budget with some headroom.

    >>> approx_tokens("ans = total_eggs * 2")
    5
    """
    return len(_TOKEN_RE.findall(text))


@dataclass(frozen=True)
class PoolMatrix:
    """One pool version's examples, rows in example-id order (which breaks selection ties)."""

    pool_id: int
    version: object  # (pools.version, pools.created_at): ids can be reused after a delete
    example_ids: np.ndarray  # (n,) int64
    question_vectors: np.ndarray  # (n, d) float32, unit rows
    answer_vectors: np.ndarray  # (n, d)
    concept_vectors: np.ndarray  # (n, d), zero rows where an example has no concepts
    complexity: np.ndarray  # (n,) normalised over the pool
    complexity_raw: np.ndarray  # (n,) line breaks
    questions: list[str]
    answers: list[str]
    passages: list[str | None]
    origins: list[str]
    token_costs: np.ndarray  # (n,) approx tokens each rendered example adds

    def __len__(self) -> int:
        return len(self.example_ids)

    @property
    def dim(self) -> int:
        return int(self.question_vectors.shape[1])


def _stack(blobs: list[bytes | None], dim: int) -> np.ndarray:
    out = np.zeros((len(blobs), dim), dtype=np.float32)
    for i, blob in enumerate(blobs):
        if blob:
            out[i] = np.frombuffer(blob, dtype=DTYPE)
    return out


_COLUMNS = (Example.id, Example.question, Example.answer, Example.passage, Example.origin,
            Example.complexity, Example.question_embedding, Example.answer_embedding,
            Example.concepts_embedding)


def load_pool_matrix(session: Session, pool_id: int, version: object, *, dim: int | None = None,
                     example_separator_tokens: int = 1,
                     states: Sequence[str] | None = None) -> PoolMatrix:
    """Read a pool's examples in one query and stack their embeddings; with `states`, only
    the examples in those review states (what selection may use: app/examples/review.py)."""
    stmt = select(*_COLUMNS).where(Example.pool_id == pool_id)
    if states is not None:
        stmt = stmt.where(Example.review_state.in_(list(states)))
    rows = session.execute(stmt.order_by(Example.id)).all()
    return _matrix(rows, pool_id, version, dim=dim, example_separator_tokens=example_separator_tokens)


def load_rows_matrix(session: Session, pool_id: int, version: object, ids: list[int], *,
                     complexity_range: tuple[int, int], example_separator_tokens: int = 1) -> PoolMatrix:
    """Only the given examples (the candidates the database found), rows in id order, with
    complexity normalised over the whole pool's `complexity_range` (min, max) as the full
    matrix would have it."""
    rows = session.execute(select(*_COLUMNS).where(Example.id.in_(ids)).order_by(Example.id)).all()
    return _matrix(rows, pool_id, version, complexity_range=complexity_range,
                   example_separator_tokens=example_separator_tokens)


def _matrix(rows, pool_id: int, version: object, *, dim: int | None = None,
            complexity_range: tuple[int, int] | None = None, example_separator_tokens: int = 1) -> PoolMatrix:
    n = len(rows)
    if dim is None:
        dim = len(rows[0].question_embedding) // DTYPE.itemsize if n else 0
    q_blobs = [r.question_embedding for r in rows]
    a_blobs = [r.answer_embedding for r in rows]
    if n and all(len(b) == dim * DTYPE.itemsize for b in q_blobs):
        questions_m = np.frombuffer(b"".join(q_blobs), dtype=DTYPE).reshape(n, dim).astype(np.float32)
    else:
        questions_m = _stack(q_blobs, dim)
    if n and all(len(b) == dim * DTYPE.itemsize for b in a_blobs):
        answers_m = np.frombuffer(b"".join(a_blobs), dtype=DTYPE).reshape(n, dim).astype(np.float32)
    else:
        answers_m = _stack(a_blobs, dim)
    concepts_m = _stack([r.concepts_embedding for r in rows], dim)
    raw = np.array([int(r.complexity or 0) for r in rows], dtype=np.int64)
    questions = [r.question for r in rows]
    answers = [r.answer for r in rows]
    passages = [r.passage for r in rows]
    costs = np.array(
        [approx_tokens(q) + approx_tokens(a) + approx_tokens(p or "") + 8 + example_separator_tokens
         for q, a, p in zip(questions, answers, passages)],
        dtype=np.int64,
    )
    return PoolMatrix(
        pool_id=pool_id,
        version=version,
        example_ids=np.array([r.id for r in rows], dtype=np.int64),
        question_vectors=np.ascontiguousarray(questions_m),
        answer_vectors=np.ascontiguousarray(answers_m),
        concept_vectors=concepts_m,
        complexity=normalise_complexity(raw, complexity_range),
        complexity_raw=raw,
        questions=questions,
        answers=answers,
        passages=passages,
        origins=[r.origin for r in rows],
        token_costs=costs,
    )


class MatrixCache:
    """Pool matrices by pool id, each valid for one pool version; LRU over pools.

    >>> cache = MatrixCache(max_pools=4)
    >>> cache.get(1, version=3) is None
    True
    """

    def __init__(self, max_pools: int = 16) -> None:
        self.max_pools = max_pools
        self._items: OrderedDict[int, PoolMatrix] = OrderedDict()
        self._lock = threading.Lock()
        self._loading: dict[int, threading.Lock] = {}
        self.loads = 0

    def get(self, pool_id: int, *, version: object) -> PoolMatrix | None:
        with self._lock:
            item = self._items.get(pool_id)
            if item is None or item.version != version:
                return None
            self._items.move_to_end(pool_id)
            return item

    def get_or_load(self, session: Session, pool_id: int, version: object,
                    states: Sequence[str] | None = None) -> PoolMatrix:
        """The cached matrix, or one load (concurrent requests for the same pool wait for it).
        `states` must be part of `version` (it is the same for one pool version)."""
        item = self.get(pool_id, version=version)
        if item is not None:
            return item
        with self._lock:
            gate = self._loading.setdefault(pool_id, threading.Lock())
        with gate:
            item = self.get(pool_id, version=version)
            if item is not None:
                return item
            item = load_pool_matrix(session, pool_id, version, states=states)
            self.loads += 1
            with self._lock:
                self._items[pool_id] = item
                self._items.move_to_end(pool_id)
                while len(self._items) > self.max_pools:
                    self._items.popitem(last=False)
            return item

    def invalidate(self, pool_id: int | None = None) -> None:
        with self._lock:
            if pool_id is None:
                self._items.clear()
            else:
                self._items.pop(pool_id, None)
