"""A pool turns an LLM metric off with weight 0 in its selection_params (that feature is then
never asked for), and Scheme 1 calibrated on held-out questions keeps about the paper's share
of the fixed prompt instead of nearly all of it."""

from __future__ import annotations

from dataclasses import dataclass

from sqlalchemy import select

from app.evaluation.calibrate import calibrate, store_calibration
from app.selection import SelectionService
from app.selection.features import LlmText
from app.store.models import Pool


@dataclass
class Q:
    question: str
    passage: str | None = None


class CountingFeatures:
    name = "counting"

    def __init__(self) -> None:
        self.concept_calls = 0
        self.rough_calls = 0

    def concepts(self, text: str) -> LlmText:
        self.concept_calls += 1
        return LlmText("multiplication, subtraction, money", 1)

    def rough_answer(self, question, *, passage=None, domain="math") -> LlmText:
        self.rough_calls += 1
        return LlmText("total = 16 - 3 - 4\nans = total * 2", 1)


def _set_params(sessions, pool: str, params: dict) -> None:
    with sessions() as session:
        row = session.scalar(select(Pool).where(Pool.name == pool))
        row.selection_params = params
        row.version += 1
        session.commit()


def test_weight_zero_on_the_pool_means_the_feature_is_never_computed(gsm8k_pool, embedder, test_questions):
    sessions, pool, _ = gsm8k_pool
    _set_params(sessions, pool, {"weights": {"concept": 0.0}})
    source = CountingFeatures()
    service = SelectionService(sessions, embedder, source)
    result = service.select(pool, test_questions[0])
    assert (source.concept_calls, source.rough_calls) == (0, 1)
    assert all(e.metrics.concept == 0 for e in result.examples)
    _set_params(sessions, pool, {})


def test_calibrated_scheme1_keeps_about_the_target_number_of_examples(gsm8k_pool, embedder, test_questions):
    sessions, pool, _ = gsm8k_pool
    source = CountingFeatures()
    service = SelectionService(sessions, embedder, source)
    held_out, test = [Q(q) for q in test_questions[:12]], test_questions[40:60]
    default_mean = sum(len(service.select(pool, q).examples) for q in test) / len(test)
    target = 0.45 * 9  # the paper's share of GSM8K's fixed 9-example prompt
    result = calibrate(service, pool, held_out, target=target)
    assert source.concept_calls <= len(held_out) + len(test)  # features once per question
    assert abs(result["mean_examples"] - target) <= 1.0
    store_calibration(sessions, pool, result, "12 held-out questions")
    service.invalidate()
    calibrated_mean = sum(len(service.select(pool, q).examples) for q in test) / len(test)
    assert abs(calibrated_mean - target) <= 1.5, (default_mean, calibrated_mean, result)
    with sessions() as session:
        stored = session.scalar(select(Pool.selection_params).where(Pool.name == pool))
    assert stored["epsilon"] == result["epsilon"] and stored["calibration"]["questions"] == 12


def test_calibration_keeps_prompts_within_the_token_share(gsm8k_pool, embedder, test_questions):
    sessions, pool, _ = gsm8k_pool
    service = SelectionService(sessions, embedder, CountingFeatures())
    held_out = [Q(q) for q in test_questions[:8]]
    # a target of every example would take the whole prompt; the token share caps it
    result = calibrate(service, pool, held_out, target=9, token_share=0.45)
    assert result["mean_prompt_tokens"] <= 0.45 * result["fixed_prompt_tokens"], result
    unbounded = calibrate(service, pool, held_out, target=9)
    assert unbounded["mean_examples"] > result["mean_examples"]


def test_llm_metrics_are_kept_only_when_they_answer_more_train_questions_right(
        gsm8k_pool, embedder, test_questions):
    from app.evaluation.calibrate import calibrate_metrics

    @dataclass
    class Scored:
        correct: bool
        llm_seconds: float
        feature_seconds: float

    sessions, pool, _ = gsm8k_pool
    service = SelectionService(sessions, embedder, CountingFeatures())
    held_out = [Q(q) for q in test_questions[:4]]
    weights = {"relevance": 1.0, "concept": 0.5, "complexity": 0.1, "similarity": 0.5}
    seen: list[dict] = []

    def solve(right_with_llm: int):
        def run(q, overrides):
            seen.append(overrides)
            with_llm = overrides["weights"]["concept"] > 0
            index = held_out.index(q)
            correct = index < right_with_llm if with_llm else index < 2
            return Scored(correct, 2.0 if with_llm else 1.0, 1.0 if with_llm else 0.0)
        return run

    tie = calibrate_metrics(service, solve(2), pool, held_out, target=4, token_share=0.45,
                            weights=weights)
    assert tie["chosen"] == "without_llm_metrics"
    assert tie["weights"]["concept"] == 0 and tie["weights"]["similarity"] == 0
    assert tie["weights"]["relevance"] == 1.0
    assert {o["epsilon"] for o in seen} >= {tie["epsilon"]}
    better = calibrate_metrics(service, solve(3), pool, held_out, target=4, token_share=0.45,
                               weights=weights)
    assert better["chosen"] == "with_llm_metrics" and better["weights"] == weights
    assert better["candidates"]["without_llm_metrics"]["correct"] == 2
    store_calibration(sessions, pool, tie, "4 held-out questions")
    with sessions() as session:
        stored = session.scalar(select(Pool.selection_params).where(Pool.name == pool))
    assert stored["weights"]["concept"] == 0 and stored["calibration"]["chosen"] == "without_llm_metrics"
    _set_params(sessions, pool, {})


def test_select_variants_equals_one_select_per_variant(gsm8k_pool, embedder, test_questions):
    sessions, pool, _ = gsm8k_pool
    source = CountingFeatures()
    service = SelectionService(sessions, embedder, source)
    variants = [{"epsilon": 0.001, "delta": 0.5}, {"epsilon": 0.05, "delta": 0.1}, {"epsilon": 0.2}]
    together = service.select_variants(pool, test_questions[3], variants=variants)
    assert source.concept_calls == 1
    for variant, out in zip(variants, together, strict=True):
        alone = service.select(pool, test_questions[3], overrides=variant)
        assert [e.id for e in out.examples] == [e.id for e in alone.examples], variant
        assert out.prompt == alone.prompt and out.params == alone.params
    assert len({len(o.examples) for o in together}) > 1
