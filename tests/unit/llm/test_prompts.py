"""Prompt templates: every role has one, renders examples then the open query, has stops."""

from __future__ import annotations

import pytest

from app.llm import prompts

QUERY = {
    "question": "QUERY_Q",
    "answer": "x = 1\nans = x",
    "text": "QUERY_T",
    "context": "objects = ['red block']",
    "original_question": "ORIG_Q",
    "original_answer": "ans = 0",
}
SHOT = {"question": "SHOT_Q", "answer": "ans = 1", "context": "objects = ['blue bowl']"}


def test_every_role_has_a_template():
    roles = {prompts.load(name).role for name in prompts.available()}
    assert roles == set(prompts.ROLES)


@pytest.mark.parametrize("name", prompts.available())
def test_template_renders_examples_before_the_open_query_and_has_stops(name):
    tpl = prompts.load(name)
    prompt = tpl.render([SHOT] if not tpl.demos else None, QUERY)
    assert prompt.stop and prompt.max_tokens > 0
    query_block = prompts._fill(tpl.query, QUERY) + prompt.prefill
    assert prompt.text.endswith(query_block)
    if not tpl.demos:
        assert "ans = 1" in prompt.text[: -len(query_block)]


def test_question_generator_shows_the_answer_before_the_question():
    prompt = prompts.render("question_generator", [{"question": "SHOT_Q", "answer": "ans = 1"}], {"answer": "ans = 2"})
    assert prompt.text.index("ans = 1") < prompt.text.index("SHOT_Q")
    assert prompt.text.endswith("ans = 2\nQuestion:")


def test_answer_inferrer_presents_the_original_pair_then_the_refined_question():
    prompt = prompts.render("answer_inferrer", [SHOT], QUERY)
    assert prompt.text.index("ORIG_Q") < prompt.text.index("ans = 0") < prompt.text.index("QUERY_Q")


def test_builtin_demos_are_used_only_without_examples():
    with_demos = prompts.render("concept_extraction", None, {"text": "t"})
    with_shots = prompts.render("concept_extraction", [{"text": "mine", "concepts": "c"}], {"text": "t"})
    assert "baker" in with_demos.text and "baker" not in with_shots.text


def test_header_can_be_replaced_by_the_pool():
    prompt = prompts.render("code_pot_passage", [], {"context": "P", "question": "Q"}, header="MY HEADER")
    assert prompt.text.startswith("MY HEADER\n\n# Passage: P")


def test_unknown_template_names_the_choices():
    with pytest.raises(KeyError, match="code_pot"):
        prompts.load("nope")


def test_missing_fields_render_empty_and_lists_render_one_per_line():
    prompt = prompts.render("concept_extraction", [{"text": ["a", "b"], "concepts": "c"}], {})
    assert "Text: a\nb\nConcepts: c" in prompt.text


def test_prefill_ends_the_prompt_and_grammar_slots_are_filled():
    prompt = prompts.render("augment_answer_extend", None, QUERY)
    assert prompt.prefill == QUERY["original_answer"]
    assert prompt.text.endswith("Program:\n" + QUERY["original_answer"])
    assert prompt.grammar.startswith("root ::=") and "{{" not in prompt.grammar
    question = prompts.render("augment_question_extend", None, {**QUERY, "operand": 2.5})
    assert '"2.5"' in question.grammar and question.prefill == ""
    plain = prompts.render("code_pot", None, QUERY)
    assert plain.prefill == "" and plain.grammar == ""
