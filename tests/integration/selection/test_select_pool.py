"""Selection over a real pool: about four examples, never two near-duplicates, caches that
save the database and the LLM, the pool's prompt format, and POST /v1/select."""

from __future__ import annotations

import numpy as np
import pytest

from app.selection import SelectionService, StaticFeatures
from app.selection.features import LlmText, NoLlmFeatures


class CountingFeatures:
    """A stand-in LLM layer: fixed texts, one 'call' per request it answers."""

    name = "counting"

    def __init__(self) -> None:
        self.calls = 0

    def concepts(self, text: str) -> LlmText:
        self.calls += 1
        return LlmText("multiplication, subtraction, money", 1)

    def rough_answer(self, question, *, passage=None, domain="math") -> LlmText:
        self.calls += 1
        return LlmText("total = 16 - 3 - 4\nans = total * 2", 1)


def test_about_four_examples_and_never_two_near_duplicates(gsm8k_pool, embedder, test_questions):
    sessions, pool, family = gsm8k_pool
    service = SelectionService(sessions, embedder, NoLlmFeatures())
    counts = []
    for question in test_questions:
        result = service.select(pool, question)
        ids = [e.id for e in result.examples]
        families = [family[i] for i in ids]
        assert len(families) == len(set(families)), f"seed and its copy both chosen for {question!r}"
        matrix = next(iter(service.matrix_cache._items.values()))
        rows = [int(np.flatnonzero(matrix.example_ids == i)[0]) for i in ids]
        vectors = matrix.answer_vectors[rows]
        sims = vectors @ vectors.T
        np.fill_diagonal(sims, 0)
        assert sims.max(initial=0) < 0.9
        counts.append(len(ids))
    assert 3.0 <= float(np.mean(counts)) <= 5.5, counts
    assert min(counts) >= 1


def test_pool_matrix_is_read_once_and_reloaded_after_a_write(gsm8k_pool, embedder, test_questions):
    from app.examples import store as examples
    from app.examples.schemas import ExampleIn

    sessions, pool, _ = gsm8k_pool
    service = SelectionService(sessions, embedder, NoLlmFeatures())
    for question in test_questions[:5]:
        service.select(pool, question)
    assert service.matrix_cache.loads == 1
    with sessions() as session:
        row = examples.get_pool(session, pool)
        added = examples.add_examples(session, row, [ExampleIn(
            question="A farmer has 12 cows and buys 5 more. How many cows does he have?",
            answer="cows = 12\nbought = 5\nans = cows + bought")], embedder).created
        session.commit()
        new_id = added[0].id
    result = service.select(pool, "A farmer has 20 cows and buys 7 more. How many cows are there now?")
    assert service.matrix_cache.loads == 2
    assert new_id in [e.id for e in result.examples]
    with sessions() as session:
        examples.delete_example(session, examples.get_pool(session, pool), new_id)
        session.commit()
    result = service.select(pool, "A farmer has 20 cows and buys 7 more. How many cows are there now?")
    assert service.matrix_cache.loads == 3 and new_id not in [e.id for e in result.examples]


def test_question_features_are_computed_once(gsm8k_pool, embedder, test_questions):
    sessions, pool, _ = gsm8k_pool
    source = CountingFeatures()
    service = SelectionService(sessions, embedder, source)
    first = service.select(pool, test_questions[0])
    assert first.llm_calls == 2 and source.calls == 2
    assert first.concepts and first.rough_answer
    again = service.select(pool, test_questions[0], overrides={"epsilon": 0.05})
    assert again.llm_calls == 0 and source.calls == 2
    # weights that ignore the LLM metrics make no LLM calls at all
    fresh = service.select(pool, test_questions[1], overrides={"weights": {"concept": 0, "similarity": 0}})
    assert fresh.llm_calls == 0 and source.calls == 2
    # the rough answer moves the similarity metric
    assert any(e.metrics.similarity != 0 for e in first.examples)


def test_prompt_is_rendered_in_pot_format_with_best_example_last(gsm8k_pool, embedder, test_questions):
    sessions, pool, _ = gsm8k_pool
    service = SelectionService(sessions, embedder, NoLlmFeatures())
    question = test_questions[3]
    result = service.select(pool, question)
    assert result.prompt.endswith(f"Question: {question}\n# Python code, return ans\n")
    blocks = result.prompt.split("\n\n")
    assert len(blocks) >= len(result.examples) + 1
    for example in result.examples:
        assert f"Question: {example.question}\n# Python code, return ans\n{example.answer.strip()}" in result.prompt
    scores = [e.score for e in result.examples]
    assert scores[-1] == max(scores)
    assert all(set(e.metrics.model_dump()) == {"relevance", "concept", "complexity", "similarity"}
               for e in result.examples)
    chosen_in_trace = [s.chosen for s in result.trace]
    assert set(e.id for e in result.examples) <= set(chosen_in_trace)


def test_budget_exact_k_and_strategies(gsm8k_pool, embedder, test_questions):
    sessions, pool, _ = gsm8k_pool
    service = SelectionService(sessions, embedder, StaticFeatures())
    question = test_questions[5]
    small = service.select(pool, question, overrides={"token_budget": 180})
    assert small.prompt_tokens <= 180
    assert service.select(pool, question, overrides={"exact_k": 6}).stop_reason == "exact_k"
    assert len(service.select(pool, question, overrides={"exact_k": 6}).examples) == 6
    for strategy in ("top_k", "mmr"):
        r = service.select(pool, question, strategy=strategy, overrides={"exact_k": 4})
        assert len(r.examples) == 4 and r.strategy == strategy
    assert len(service.select(pool, question, strategy="fixed").examples) == 9  # the seeds
    assert len(service.select(pool, question, strategy="all").examples) == 27


def test_unknown_pool_and_bad_params_are_4xx(gsm8k_pool, embedder):
    from app.errors import InvalidInput, NotFound

    sessions, _, _ = gsm8k_pool
    service = SelectionService(sessions, embedder, NoLlmFeatures())
    with pytest.raises(NotFound):
        service.select("nope", "2 + 2?")
    with pytest.raises(InvalidInput):
        service.select("gsm8k-pot", "2 + 2?", overrides={"weights": [1, 2]})


@pytest.mark.parametrize("strategy", ["fixed", "all", "top_k", "mmr"])
def test_strategies_that_read_no_llm_metric_make_no_feature_call(gsm8k_pool, embedder, test_questions,
                                                                  strategy):
    sessions, pool, _ = gsm8k_pool
    features = CountingFeatures()
    service = SelectionService(sessions, embedder, features)
    result = service.select(pool, test_questions[3], strategy=strategy)
    assert features.calls == 0 and result.llm_calls == 0
    assert result.concepts is None and result.rough_answer is None
    service.select(pool, test_questions[3], strategy="scheme1")
    assert features.calls == 2  # Scheme 1 with its default weights asks for both


def test_fixed_is_the_seed_prompt_in_pool_order_and_all_the_whole_pool(gsm8k_pool, embedder,
                                                                       test_questions):
    sessions, pool, _ = gsm8k_pool
    service = SelectionService(sessions, embedder, NoLlmFeatures())
    fixed = service.select(pool, test_questions[0], strategy="fixed")
    every = service.select(pool, test_questions[0], strategy="all")
    ids = [e.id for e in fixed.examples]
    assert ids == sorted(ids) and {e.origin for e in fixed.examples} == {"seed"}
    assert [e.id for e in every.examples] == sorted(e.id for e in every.examples)
    assert {e.origin for e in every.examples} == {"seed", "augmented"}
    # best_last does not reorder a fixed prompt; question text is the same for both orders
    again = service.select(pool, test_questions[0], strategy="fixed", order="best_first")
    assert [e.id for e in again.examples] == ids
