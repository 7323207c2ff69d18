"""The three stages with a scripted LLM, the real sandbox and a tiny deterministic embedding."""

import re

import pytest

from app.augmentation.adapters import SandboxExecutor
from app.core.augmentation import (
    NOT_A_QUESTION,
    QUESTION_ADDED_NUMBERS,
    QUESTION_LOST_NUMBERS,
    QUESTION_MISSING_OPERAND,
    QUESTION_UNCHANGED,
    SAME_AS_SOURCE,
    AugmentEnv,
    Item,
    augment_seed,
)
from app.core.consistency import CANDIDATE_FAILED, OUTPUT_MISMATCH
from tests.augmentation_doubles import PythonEvalExecutor, ScriptedGenerator, bag_of_words_embed

SEED = Item("Sam has 5 apples and buys 3 more. How many apples does he have?",
            "apples = 5\nbought = 3\nans = apples + bought")
OTHER = Item("A box holds 6 eggs. How many eggs are in 4 boxes?",
             "eggs_per_box = 6\nboxes = 4\nans = eggs_per_box * boxes")
REPHRASED = "Sam owns 5 apples, then he gets 3 more apples. How many apples are there now?"


def env_for(generator, sandbox, **kw):
    kw.setdefault("threshold", 0.5)
    return AugmentEnv(generator=generator, executor=SandboxExecutor(sandbox),
                      embed=bag_of_words_embed, references=[SEED, OTHER], **kw)


def test_a_seed_rephrased_by_a_scripted_llm_is_accepted_in_process():
    # app.core.augmentation's module example, with stand-ins for the LLM, sandbox and embedder
    env = AugmentEnv(generator=ScriptedGenerator({"question_rephraser": ["What is 2 plus 3?"],
                                                  "answer_inferrer": ["ans = 2 + 3"]}),
                     executor=PythonEvalExecutor(), embed=bag_of_words_embed, threshold=0.6)
    report = augment_seed(env, Item("What is 2 + 3?", "ans = 2 + 3"), stages=(1,))
    assert [(c.stage, c.item.question, c.item.output) for c in report.accepted] == [
        (1, "What is 2 plus 3?", 5)]


def test_stage1_accepts_a_rephrased_question_with_a_consistent_answer(sandbox):
    gen = ScriptedGenerator({"question_rephraser": [REPHRASED],
                             "answer_inferrer": ["apples = 5\nmore = 3\nans = apples + more"]})
    report = augment_seed(env_for(gen, sandbox), SEED, stages=(1,))
    [accepted] = report.accepted
    assert (accepted.stage, accepted.iteration, accepted.source) == (1, 0, None)
    assert accepted.item.question == REPHRASED and accepted.item.output == 8
    # the rephraser sees the other seed as its example, never the seed itself
    template, examples, query = gen.calls[0]
    assert template == "question_rephraser" and query["question"] == SEED.question
    assert [e["answer"] for e in examples] == [OTHER.answer]


def test_stage1_retries_until_consistent_and_records_each_reason(sandbox):
    gen = ScriptedGenerator({
        "question_rephraser": [SEED.question, "Sam has apples and buys 3. How many?",
                               "Sam has 5 apples and buys 3 more, then 2 more. How many?",
                               "Sam has 5 apples and buys 3 more.", REPHRASED, REPHRASED],
        "answer_inferrer": ["ans = 5 - 3", "apples = 5\nbought = 3\nans = apples + bought"]})
    report = augment_seed(env_for(gen, sandbox, retries=5), SEED, stages=(1,))
    reasons = [r.reason for r in report.rejected]
    assert reasons == [QUESTION_UNCHANGED, QUESTION_LOST_NUMBERS, QUESTION_ADDED_NUMBERS,
                       NOT_A_QUESTION, OUTPUT_MISMATCH]
    assert report.accepted[0].attempt == 5 and report.attempts == 6


def test_stage1_gives_up_after_retries(sandbox):
    gen = ScriptedGenerator({"question_rephraser": [REPHRASED],
                             "answer_inferrer": ["ans = undefined_name + 1"]})
    report = augment_seed(env_for(gen, sandbox, retries=1), SEED, stages=(1,))
    assert report.accepted == [] and [r.reason for r in report.rejected] == [CANDIDATE_FAILED] * 2


def test_stage2_answers_the_refined_question_from_a_different_seed(sandbox):
    gen = ScriptedGenerator({
        "question_rephraser": [REPHRASED],
        "answer_inferrer": ["apples = 5\nmore = 3\nans = apples + more"],
        "answer_generator": ["apples = 5\nmore = 3\nans = apples + more",
                             "apples = 5\nmore = 3\ntotal = apples + more\nans = total"]})
    report = augment_seed(env_for(gen, sandbox), SEED, stages=(1, 2))
    stage1, stage2 = report.accepted
    assert stage2.stage == 2 and stage2.source == 0 and stage2.item.question == stage1.item.question
    assert report.rejected[0].reason == SAME_AS_SOURCE
    generator_calls = [c for c in gen.calls if c[0] == "answer_generator"]
    assert generator_calls[0][2] == {"question": REPHRASED}
    assert all(SEED.answer not in [e["answer"] for e in c[1]] for c in generator_calls)


def test_stage2_answers_the_seed_question_when_no_answer_to_the_refined_one_passes(sandbox):
    gen = ScriptedGenerator({
        "question_rephraser": [REPHRASED],
        "answer_inferrer": ["apples = 5\nmore = 3\nans = apples + more"],
        "answer_generator": ["ans = 5 - 3", "ans = 5 * 3",
                             "apples = 5\nmore = 3\ntotal = apples + more\nans = total"]})
    report = augment_seed(env_for(gen, sandbox, retries=1), SEED, stages=(1, 2))
    stage1, stage2 = report.accepted
    assert stage2.stage == 2 and stage2.source is None and stage2.item.question == SEED.question
    assert [r.reason for r in report.rejected] == [OUTPUT_MISMATCH] * 2
    questions = [c[2]["question"] for c in gen.calls if c[0] == "answer_generator"]
    assert questions == [REPHRASED, REPHRASED, SEED.question]


def test_stage2_does_not_repeat_the_seed_question_when_stage1_found_nothing(sandbox):
    gen = ScriptedGenerator({"question_rephraser": [SEED.question],
                             "answer_generator": ["ans = 5 - 3"]})
    report = augment_seed(env_for(gen, sandbox, retries=1), SEED, stages=(1, 2))
    assert report.accepted == []
    assert sum(c[0] == "answer_generator" for c in gen.calls) == 2


class Cooperative:
    """Writes a question that states every number of the program it is shown, and infers
    exactly that program back; otherwise follows a script."""

    def __init__(self, script):
        self.scripted = ScriptedGenerator(script)
        self.programs = {}

    def generate(self, template, examples, query, *, attempt):
        if template == "question_generator":
            numbers = re.findall(r"\d+(?:\.\d+)?", query["answer"])
            question = f"Start from {' then '.join(numbers)} (case {len(self.programs)}). What is it?"
            self.programs[question] = query["answer"]
            return question
        if template == "answer_inferrer" and query["question"] in self.programs:
            return self.programs[query["question"]]
        return self.scripted.generate(template, examples, query, attempt=attempt)


def test_stage3_iterations_build_on_each_other_with_known_outputs(sandbox):
    gen = Cooperative({"question_rephraser": [REPHRASED],
                       "answer_inferrer": ["apples = 5\nmore = 3\nans = apples + more"]})
    report = augment_seed(env_for(gen, sandbox, threshold=0.3), SEED, stages=(1, 3), iterations=3)
    stage3 = [c for c in report.accepted if c.stage == 3]
    assert [c.iteration for c in stage3] == [1, 2, 3]
    assert [c.source for c in stage3] == [0, 1, 2]          # stage 1, then the previous one
    previous = report.accepted[0].item
    for c in stage3:
        assert c.item.answer.count("\n") == previous.answer.count("\n") + 2
        result = sandbox.run(c.item.answer)
        assert result.error is None and result.ans == pytest.approx(c.item.output)
        assert str(c.operation["operand"]) in c.item.question
        previous = c.item


def test_stage3_rejects_a_question_without_the_new_number(sandbox):
    gen = ScriptedGenerator({"question_generator": ["How many apples are there?"],
                             "answer_inferrer": [SEED.answer]})
    report = augment_seed(env_for(gen, sandbox, retries=1), SEED, stages=(3,), iterations=2)
    assert report.accepted == []
    assert [r.reason for r in report.rejected] == [QUESTION_MISSING_OPERAND] * 2
    assert not any(c[0] == "answer_inferrer" for c in gen.calls)   # no LLM call wasted


def test_seed_whose_program_fails_is_skipped_not_raised(sandbox):
    gen = ScriptedGenerator({})
    broken = Item("How many chickens?", "ans = num_of_chickens * 2")
    report = augment_seed(env_for(gen, sandbox), broken)
    assert report.skipped.startswith("original_failed") and "NameError" in report.skipped
    assert gen.calls == [] and report.accepted == []


def test_passage_problems_reword_the_question_and_keep_the_passage(sandbox):
    seed = Item("How many red stickers does James have?",
                "red = 93\nused = 31\nans = red - used",
                passage="James bought 93 red stickers and used 31 of them.")
    gen = ScriptedGenerator({
        "question_rephraser": ["How many red stickers are left?"],
        "answer_inferrer": ["red = 93\nused = 31\nans = red - used"]})
    report = augment_seed(env_for(gen, sandbox), seed, stages=(1,))
    assert gen.calls[0][2]["question"] == seed.question
    inferrer_query = gen.calls[1][2]
    assert inferrer_query["original_question"].startswith("James bought 93")
    assert inferrer_query["question"] == ("James bought 93 red stickers and used 31 of them. "
                                          "How many red stickers are left?")
    item = report.accepted[0].item
    assert (item.passage, item.question) == (seed.passage, "How many red stickers are left?")
