"""The four selection metrics of the paper's CalculateMetrics (section 3.2), over a whole pool.

Pure numpy: every function takes arrays and returns arrays, so a pool of 10k examples is scored by
one matrix-vector product per metric instead of a Python loop over examples.

The metric columns, in the order the weights use:

- relevance  = cos(embed(example question), embed(test question))
- concept    = cos(embed(example concepts), embed(test question concepts))   (LLM concept lists)
- complexity = line breaks in the example answer, min-max normalised over the pool
- similarity = cos(embed(example answer), embed(rough answer))   (code semantic similarity; the
  rough answer is the LLM's zero-shot attempt at the test question)

>>> import numpy as np
>>> q = np.eye(3, dtype=np.float32)
>>> relevance(q, q[0]).tolist()
[1.0, 0.0, 0.0]
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class Metric(IntEnum):
    """A column of the metric matrix, and the position of its weight: index them by name
    (``metrics[:, Metric.RELEVANCE]``, ``weights[Metric.CONCEPT]``), never by a bare number."""

    RELEVANCE = 0
    CONCEPT = 1
    COMPLEXITY = 2
    SIMILARITY = 3

    @property
    def label(self) -> str:
        """The metric's name in the API and in reports ("relevance", ...)."""
        return self.name.lower()


METRIC_NAMES: tuple[str, ...] = tuple(m.label for m in Metric)
N_METRICS = len(Metric)


def l2_normalise(vectors: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length (zero rows stay zero), as float32."""
    arr = np.asarray(vectors, dtype=np.float32)
    norms = np.linalg.norm(arr, axis=-1, keepdims=True)
    return np.divide(arr, norms, out=np.zeros_like(arr), where=norms > 0)


def cosine(a: np.ndarray, b: np.ndarray) -> float:
    """Cosine similarity of two vectors; 0.0 when either is all zeros."""
    a = np.asarray(a, dtype=np.float32).ravel()
    b = np.asarray(b, dtype=np.float32).ravel()
    denom = float(np.linalg.norm(a) * np.linalg.norm(b))
    return float(a @ b) / denom if denom > 0 else 0.0


def cosine_to_rows(matrix: np.ndarray, vector: np.ndarray, *, normalised: bool = True) -> np.ndarray:
    """Cosine of every row of `matrix` (n, d) with `vector` (d,) -> (n,) float32.

    With `normalised=True` (the store keeps L2-normalised embeddings) this is a single
    matrix-vector product; otherwise both sides are normalised first.
    """
    m = np.asarray(matrix, dtype=np.float32)
    v = np.asarray(vector, dtype=np.float32).ravel()
    if m.shape[0] == 0:
        return np.zeros(0, dtype=np.float32)
    if not normalised:
        m = l2_normalise(m)
        v = l2_normalise(v[None, :])[0]
    return m @ v


def pairwise_cosine(vectors: np.ndarray, *, normalised: bool = True) -> np.ndarray:
    """(n, d) -> (n, n) cosine similarity matrix."""
    m = np.asarray(vectors, dtype=np.float32)
    if not normalised:
        m = l2_normalise(m)
    return m @ m.T


def relevance(question_vectors: np.ndarray, query_vector: np.ndarray) -> np.ndarray:
    """cos(example question, test question) for every example."""
    return cosine_to_rows(question_vectors, query_vector)


def concept(concept_vectors: np.ndarray, query_concepts_vector: np.ndarray | None) -> np.ndarray:
    """cos(example concepts, test question concepts); zeros when the question has no concepts."""
    if query_concepts_vector is None:
        return np.zeros(len(concept_vectors), dtype=np.float32)
    return cosine_to_rows(concept_vectors, query_concepts_vector)


def similarity(answer_vectors: np.ndarray, rough_answer_vector: np.ndarray | None) -> np.ndarray:
    """Code semantic similarity: cos(example answer, LLM rough answer); zeros without one."""
    if rough_answer_vector is None:
        return np.zeros(len(answer_vectors), dtype=np.float32)
    return cosine_to_rows(answer_vectors, rough_answer_vector)


def complexity_count(answer: str) -> int:
    """The paper's Complexity(A): the number of line breaks in the answer.

    >>> complexity_count("a = 1\\nb = 2\\nans = a + b")
    2
    """
    return answer.count("\n")


def normalise_complexity(counts: np.ndarray, bounds: tuple[float, float] | None = None) -> np.ndarray:
    """Min-max normalise raw line-break counts over the pool into [0, 1].

    A pool whose answers all have the same length carries no complexity signal: all zeros.
    `bounds` gives the pool's (min, max) when `counts` is only part of it (the candidates).

    >>> normalise_complexity(np.array([2, 4, 6])).tolist()
    [0.0, 0.5, 1.0]
    >>> normalise_complexity(np.array([4]), bounds=(2, 6)).tolist()
    [0.5]
    """
    c = np.asarray(counts, dtype=np.float32)
    if c.size == 0:
        return c
    lo, hi = (float(c.min()), float(c.max())) if bounds is None else (float(bounds[0]), float(bounds[1]))
    if hi <= lo:
        return np.zeros_like(c)
    return (c - lo) / (hi - lo)


def metric_matrix(
    *,
    question_vectors: np.ndarray,
    concept_vectors: np.ndarray,
    answer_vectors: np.ndarray,
    complexity: np.ndarray,
    query_vector: np.ndarray,
    query_concepts_vector: np.ndarray | None,
    rough_answer_vector: np.ndarray | None,
    rows: np.ndarray | None = None,
) -> np.ndarray:
    """All four metrics as an (n, 4) float32 matrix, columns in METRIC_NAMES order.

    `complexity` is the pool-normalised column (see `normalise_complexity`). `rows` restricts the
    computation to a subset of the pool (e.g. the top-K candidates) without copying the rest.
    """
    if rows is not None:
        question_vectors = question_vectors[rows]
        concept_vectors = concept_vectors[rows]
        answer_vectors = answer_vectors[rows]
        complexity = complexity[rows]
    out = np.empty((len(question_vectors), N_METRICS), dtype=np.float32)
    out[:, Metric.RELEVANCE] = relevance(question_vectors, query_vector)
    out[:, Metric.CONCEPT] = concept(concept_vectors, query_concepts_vector)
    out[:, Metric.COMPLEXITY] = complexity
    out[:, Metric.SIMILARITY] = similarity(answer_vectors, rough_answer_vector)
    return out
