"""Scheme 1 (paper section 3.2) pinned on small hand-made pools: no embedder, no database."""

from __future__ import annotations

import numpy as np
import pytest

from app.core.selection import (
    STRATEGIES,
    Selection,
    SelectionInput,
    SelectionParams,
    get_strategy,
    scheme1,
    top_k_rows,
)

RELEVANCE_ONLY = (1.0, 0.0, 0.0, 0.0)


def unrelated_answers(n: int, dim: int = 16) -> np.ndarray:
    """n answers that share nothing (orthogonal unit vectors)."""
    return np.eye(n, dim, dtype=np.float32)


def pool(relevance: list[float], answers: np.ndarray | None = None, **kw) -> SelectionInput:
    m = np.zeros((len(relevance), 4), dtype=np.float32)
    m[:, 0] = relevance
    if answers is None:
        answers = unrelated_answers(len(relevance))
    return SelectionInput(metrics=m, answer_vectors=answers, **kw)


def test_epsilon_stop_when_best_score_improves_by_less_than_epsilon():
    # best scores 0.9, 0.7, 0.5, 0.49, ...: the 0.5 -> 0.49 step is below epsilon = 0.05
    sel = scheme1(pool([0.9, 0.7, 0.5, 0.49, 0.2]), SelectionParams(weights=RELEVANCE_ONLY, epsilon=0.05))
    assert sel.indices == (0, 1, 2, 3)
    assert sel.stop_reason == "epsilon"
    assert sel.trace[-1].stop == "epsilon"


def test_epsilon_zero_runs_until_max_examples():
    sel = scheme1(pool([0.9, 0.8, 0.7, 0.6, 0.5]), SelectionParams(weights=RELEVANCE_ONLY, epsilon=0.0, max_examples=3))
    assert sel.indices == (0, 1, 2)
    assert sel.stop_reason == "max_examples"


def test_delta_prunes_near_duplicate():
    answers = unrelated_answers(5)
    dup = answers[0] + 0.05 * answers[4]
    answers[1] = dup / np.linalg.norm(dup)  # row 1 is a near-copy of row 0 (cos ~ 0.999)
    inputs = pool([0.9, 0.85, 0.6, 0.4, 0.2], answers)
    sel = scheme1(inputs, SelectionParams(weights=RELEVANCE_ONLY, epsilon=0.01, delta=0.3, max_examples=3))
    assert 1 not in sel.indices
    assert sel.indices == (0, 2, 3)
    pruned = [s for s in sel.trace if s.pruned is not None]
    assert [s.pruned for s in pruned] == [1]
    r0, r1 = pruned[0].redundancy
    assert r0 - r1 > 0.3


def test_delta_large_keeps_near_duplicate():
    answers = unrelated_answers(4)
    answers[1] = answers[0]
    sel = scheme1(pool([0.9, 0.8, 0.6, 0.4], answers), SelectionParams(weights=RELEVANCE_ONLY, epsilon=0.0, delta=2.0))
    assert sel.indices == (0, 1, 2, 3)


def test_exact_duplicate_with_equal_score_is_pruned_not_a_stop():
    # an exact copy has exactly the same score; the stop test must not end selection on it
    answers = unrelated_answers(6)
    answers[1] = answers[0]
    answers[3] = answers[2]
    inputs = pool([0.9, 0.9, 0.7, 0.7, 0.5, 0.3], answers)
    sel = scheme1(inputs, SelectionParams(weights=RELEVANCE_ONLY, epsilon=0.01, delta=0.3))
    assert sel.indices == (0, 2, 4, 5)
    assert [s.pruned for s in sel.trace if s.pruned is not None] == [1, 3]


def test_most_redundant_member_of_the_closest_pair_is_pruned():
    # rows 0 and 2 are near-copies; row 2 is also close to row 1, so row 2 is the one to go
    a = np.zeros((4, 8), dtype=np.float32)
    a[0] = [1, 0, 0, 0, 0, 0, 0, 0]
    a[1] = [0, 1, 0, 0, 0, 0, 0, 0]
    a[2] = [0.97, 0.24, 0, 0, 0, 0, 0, 0]
    a[3] = [0, 0, 1, 0, 0, 0, 0, 0]
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    sel = scheme1(pool([0.9, 0.8, 0.7, 0.5], a), SelectionParams(weights=RELEVANCE_ONLY, epsilon=0.0, delta=0.5))
    assert 2 not in sel.indices and sel.indices == (0, 1, 3)


def test_exact_k_ignores_epsilon_and_returns_k():
    relevance = [0.9, 0.89, 0.88, 0.87, 0.86, 0.85]
    params = SelectionParams(weights=RELEVANCE_ONLY, epsilon=0.5, exact_k=4)
    sel = scheme1(pool(relevance), params)
    assert sel.indices == (0, 1, 2, 3)
    assert sel.stop_reason == "exact_k"


def test_exact_k_refills_after_pruning():
    answers = unrelated_answers(6)
    answers[1] = answers[0]
    sel = scheme1(pool([0.9, 0.85, 0.8, 0.7, 0.6, 0.5], answers),
                  SelectionParams(weights=RELEVANCE_ONLY, delta=0.3, exact_k=3))
    assert sel.indices == (0, 2, 3)


def test_exact_k_larger_than_pool_returns_everything_left():
    sel = scheme1(pool([0.9, 0.5]), SelectionParams(weights=RELEVANCE_ONLY, exact_k=5))
    assert sel.indices == (0, 1)
    assert sel.stop_reason == "exhausted"


def test_token_budget_skips_examples_that_do_not_fit():
    costs = np.array([50, 200, 40, 30, 30])
    inputs = pool([0.9, 0.8, 0.7, 0.6, 0.5], token_costs=costs)
    sel = scheme1(inputs, SelectionParams(weights=RELEVANCE_ONLY, epsilon=0.0, token_budget=130))
    assert sel.indices == (0, 2, 3)  # 50 + 40 + 30 = 120 <= 130; row 1 (200) and row 4 skipped
    assert sum(int(costs[i]) for i in sel.indices) <= 130
    assert 1 in sel.trace[1].skipped_over_budget


def test_token_budget_too_small_for_anything_returns_empty():
    inputs = pool([0.9, 0.8], token_costs=np.array([100, 100]))
    sel = scheme1(inputs, SelectionParams(weights=RELEVANCE_ONLY, token_budget=10))
    assert sel.indices == ()
    assert sel.stop_reason == "budget"


def test_ties_broken_by_pool_order():
    inputs = pool([0.5, 0.7, 0.7, 0.7, 0.1])
    params = SelectionParams(weights=RELEVANCE_ONLY, epsilon=0.0, delta=2.0, max_examples=3)
    first = scheme1(inputs, params)
    assert first.indices == (1, 2, 3)
    for _ in range(5):
        assert scheme1(inputs, params) == first


def test_ties_within_float_noise_are_ties():
    inputs = pool([0.7000001, 0.7, 0.1])
    sel = scheme1(inputs, SelectionParams(weights=RELEVANCE_ONLY, epsilon=0.0, delta=2.0, max_examples=1))
    assert sel.indices == (0,)
    inputs = pool([0.7, 0.7000001, 0.1])
    sel = scheme1(inputs, SelectionParams(weights=RELEVANCE_ONLY, epsilon=0.0, delta=2.0, max_examples=1))
    assert sel.indices == (0,)


def test_candidates_are_top_k_by_relevance_not_by_score():
    m = np.array([[0.9, 0, 0, 0], [0.8, 0, 0, 0], [0.1, 0, 1.0, 0]], dtype=np.float32)
    inputs = SelectionInput(metrics=m, answer_vectors=unrelated_answers(3))
    sel = scheme1(inputs, SelectionParams(weights=(1, 0, 5, 0), candidates=2, epsilon=0.0))
    assert sel.candidates == (0, 1)
    assert 2 not in sel.indices


def test_weights_reorder_the_greedy_choice():
    m = np.array([[0.9, 0.0, 0.0, 0.0], [0.6, 0.9, 0.0, 0.9]], dtype=np.float32)
    inputs = SelectionInput(metrics=m, answer_vectors=unrelated_answers(2))
    assert scheme1(inputs, SelectionParams(weights=(1, 0, 0, 0), max_examples=1)).indices == (0,)
    assert scheme1(inputs, SelectionParams(weights=(1, 1, 0, 1), max_examples=1)).indices == (1,)


def test_prompt_order_puts_best_example_last():
    sel = scheme1(pool([0.9, 0.6, 0.3]), SelectionParams(weights=RELEVANCE_ONLY, epsilon=0.0))
    assert sel.prompt_order("best_last") == [2, 1, 0]
    assert sel.prompt_order("best_first") == [0, 1, 2]


def test_top_k_rows_partial_sort_matches_full_sort():
    rng = np.random.default_rng(1)
    values = np.round(rng.random(2000), 2)  # many ties
    full = np.lexsort((np.arange(2000), -values))[:37]
    assert top_k_rows(values, 37).tolist() == full.tolist()


def test_params_merge_ignores_none_and_accepts_named_weights():
    p = SelectionParams().merged({"epsilon": 0.1, "delta": None, "weights": {"complexity": 0.0}})
    assert p.epsilon == 0.1 and p.delta == SelectionParams().delta
    assert p.weights[2] == 0.0 and p.weights[0] == SelectionParams().weights[0]
    with pytest.raises(ValueError, match="unknown weight"):
        SelectionParams().merged({"weights": {"novelty": 1.0}})
    with pytest.raises(ValueError):
        SelectionParams(weights=(1.0, 2.0))


@pytest.mark.parametrize("name", sorted(STRATEGIES))
def test_every_strategy_has_the_same_interface(name):
    rng = np.random.default_rng(0)
    answers = rng.normal(size=(20, 16)).astype(np.float32)
    answers /= np.linalg.norm(answers, axis=1, keepdims=True)
    m = rng.random((20, 4)).astype(np.float32)
    inputs = SelectionInput(metrics=m, answer_vectors=answers, question_vectors=answers,
                            token_costs=np.full(20, 10))
    sel = get_strategy(name)(inputs, SelectionParams(max_examples=4, token_budget=1000))
    assert isinstance(sel, Selection) and sel.strategy == name
    assert len(sel.indices) == len(set(sel.indices)) == len(sel.scores)
    assert name in ("fixed", "all") or 1 <= len(sel.indices) <= 4
    exact = get_strategy(name)(inputs, SelectionParams(exact_k=3))
    assert len(exact.indices) == 3
    budget = get_strategy(name)(inputs, SelectionParams(token_budget=25))
    assert len(budget.indices) <= 2


def test_unknown_strategy_names_the_choices():
    with pytest.raises(KeyError, match="scheme1"):
        get_strategy("best")


def test_mmr_avoids_duplicate_questions():
    q = unrelated_answers(4)
    q[1] = q[0]
    m = np.zeros((4, 4), dtype=np.float32)
    m[:, 0] = [0.9, 0.9, 0.8, 0.1]
    sel = get_strategy("mmr")(SelectionInput(m, q, question_vectors=q), SelectionParams(exact_k=2))
    assert sel.indices == (0, 2)
