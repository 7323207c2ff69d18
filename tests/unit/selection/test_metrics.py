"""The four metrics of CalculateMetrics, in numpy."""

from __future__ import annotations

import numpy as np

from app.core import metrics


def test_cosine_handles_unnormalised_and_zero_vectors():
    assert metrics.cosine([2, 0], [5, 0]) == 1.0
    assert metrics.cosine([1, 0], [0, 3]) == 0.0
    assert metrics.cosine([0, 0], [1, 1]) == 0.0


def test_cosine_to_rows_normalises_when_asked():
    m = np.array([[2, 0], [0, 3], [1, 1]], dtype=np.float32)
    out = metrics.cosine_to_rows(m, np.array([4, 0]), normalised=False)
    np.testing.assert_allclose(out, [1.0, 0.0, np.sqrt(0.5)], rtol=1e-6)


def test_complexity_counts_line_breaks_and_normalises_over_the_pool():
    answers = ["ans = 1", "a = 1\nans = a", "a = 1\nb = 2\nc = 3\nans = a + b + c"]
    counts = np.array([metrics.complexity_count(a) for a in answers])
    assert counts.tolist() == [0, 1, 3]
    np.testing.assert_allclose(metrics.normalise_complexity(counts), [0, 1 / 3, 1])
    assert metrics.normalise_complexity(np.array([4, 4])).tolist() == [0.0, 0.0]


def test_metric_matrix_columns_follow_metric_names():
    eye = np.eye(3, dtype=np.float32)
    out = metrics.metric_matrix(
        question_vectors=eye, concept_vectors=eye[[1, 0, 2]], answer_vectors=eye[[2, 1, 0]],
        complexity=np.array([0.0, 0.5, 1.0], dtype=np.float32),
        query_vector=eye[0], query_concepts_vector=eye[0], rough_answer_vector=eye[0],
    )
    assert metrics.METRIC_NAMES == ("relevance", "concept", "complexity", "similarity")
    assert out[:, 0].tolist() == [1, 0, 0]
    assert out[:, 1].tolist() == [0, 1, 0]
    assert out[:, 2].tolist() == [0, 0.5, 1]
    assert out[:, 3].tolist() == [0, 0, 1]
    rows = metrics.metric_matrix(
        question_vectors=eye, concept_vectors=eye, answer_vectors=eye,
        complexity=np.zeros(3, dtype=np.float32), query_vector=eye[2],
        query_concepts_vector=None, rough_answer_vector=None, rows=np.array([2, 0]),
    )
    assert rows.shape == (2, 4) and rows[:, 0].tolist() == [1, 0]
    assert rows[:, 1].tolist() == [0, 0] and rows[:, 3].tolist() == [0, 0]
