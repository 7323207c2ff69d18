"""Which examples each step is shown: stage 2 the seeds most like its question, stage 3's
Question Generator and Answer Inferrer the built-in demos most like the new step; the
Question Generator modifying the current problem."""

import random

import numpy as np

from app.augmentation.adapters import LLMGenerator, SandboxExecutor
from app.core.augmentation import (
    NOT_A_QUESTION,
    QUESTION_MISSING_OPERAND,
    AugmentEnv,
    Item,
    added_lines,
    augment_seed,
    modify_program,
    most_similar,
    problem_context,
)
from tests.augmentation_doubles import ScriptedGenerator, bag_of_words_embed

APPLES = Item("Sam has 5 apples and buys 3 more apples. How many apples does he have?",
              "apples = 5\nbought = 3\nans = apples + bought")
EGGS = Item("A box holds 6 eggs. How many eggs are in 4 boxes of eggs?",
            "eggs_per_box = 6\nboxes = 4\nans = eggs_per_box * boxes")
PEARS = Item("Ann has 7 apples and buys 2 more apples. How many apples does she have now?",
             "apples = 7\nbought = 2\nans = apples + bought")
SVAMP = Item("How many red stickers does James have?", "red = 93\nused = 31\nans = red - used",
             passage="James bought 93 red stickers. He used 31 of them.")

QUESTION_DEMOS = [
    {"step": "subtotal = a - b\ngroups = 3\nans = subtotal / groups", "operand": "3",
     "original_question": "q", "added": "He splits them into 3 groups. How many in each?"},
    {"step": "subtotal = a * b\nextra = 6\nans = subtotal + extra", "operand": "6",
     "original_question": "q", "added": "She also spends $6. How much in all?"},
    {"step": "subtotal = a + b\nmultiplier = 2\nans = subtotal * multiplier", "operand": "2",
     "original_question": "q", "added": "Her brother has 2 times as many. How many?"},
    {"step": "subtotal = a + b\nremoved = 4\nans = subtotal - removed", "operand": "4",
     "original_question": "q", "added": "She sells 4 of them. How many are left?"},
]


def env_for(generator, sandbox, **kw):
    kw.setdefault("threshold", 0.3)
    return AugmentEnv(generator=generator, executor=SandboxExecutor(sandbox),
                      embed=bag_of_words_embed, **kw)


def test_most_similar_puts_the_closest_last():
    query = np.array([1.0, 0.0])
    rows = np.array([[0.0, 1.0], [0.8, 0.6], [1.0, 0.0], [0.6, 0.8]])
    assert most_similar(query, rows, 3) == [3, 1, 2]
    assert most_similar(query, rows, 0) == [] and most_similar(query, rows[:0], 2) == []


def test_stage2_shows_the_seeds_most_like_the_question_never_its_own(sandbox):
    gen = ScriptedGenerator({"answer_generator": ["ans = 0"]})
    env = env_for(gen, sandbox, references=[EGGS, APPLES, PEARS], max_references=1, retries=1)
    augment_seed(env, APPLES, stages=(2,))
    calls = [c for c in gen.calls if c[0] == "answer_generator"]
    assert len(calls) == 2
    for _, examples, _ in calls:          # the apples problem is closer than the eggs one
        assert [e["answer"] for e in examples] == [PEARS.answer]


def test_added_lines_and_problem_context():
    program, _, _ = modify_program(APPLES.answer, 8, random.Random(0))
    step = added_lines(APPLES.answer, program)
    assert step.startswith("subtotal = apples + bought\n") and step.count("\n") == 2
    assert problem_context(APPLES) == "Sam has 5 apples and buys 3 more apples."
    assert problem_context(SVAMP) == SVAMP.passage
    assert problem_context(Item("How many?", "ans = 1")) == ""


class Extending:
    """A Question Generator that adds one sentence stating the operand, and an Answer
    Inferrer that derives the program it was given back; records what each was shown."""

    def __init__(self, written=None):
        self.written = written
        self.programs = {}
        self.calls = []

    def generate(self, template, examples, query, *, attempt):
        self.calls.append((template, [dict(e) for e in examples], dict(query)))
        if template == "question_rephraser":
            return "Sam owns 5 apples and buys 3 more apples. What number of apples has he?"
        if template == "ext_question":
            text = self.written or f"Then he gets {query['operand']} more. How many now?"
            self.programs[text] = query["answer"]
            return text
        if template == "ext_infer":
            return next((p for t, p in self.programs.items() if query["question"].endswith(t)),
                        query["original_answer"])
        return query.get("original_answer", "")


TEMPLATES = {"rephrase": "question_rephraser", "infer": "answer_inferrer",
             "generate": "answer_generator", "question": "question_generator",
             "question_extend": "ext_question", "extend": "ext_infer"}


def test_stage3_modifies_the_current_problem_and_picks_demos_by_the_new_step(sandbox):
    gen = Extending()
    infer_demos = [{"added": d["added"], "question": "q", "answer": "a"} for d in QUESTION_DEMOS]
    env = env_for(gen, sandbox, templates=TEMPLATES, max_demos=1, references=[APPLES, EGGS],
                  demos={"ext_question": QUESTION_DEMOS, "ext_infer": infer_demos})
    report = augment_seed(env, SVAMP, stages=(3,), iterations=2)
    stage3 = [c for c in report.accepted if c.stage == 3]
    assert [c.iteration for c in stage3] == [1, 2]
    first = stage3[0]
    # the passage gains the new sentence; the question is the generator's new one
    assert first.item.passage.startswith(SVAMP.passage + " Then he gets ")
    assert first.item.question == "How many now?"
    assert stage3[1].item.passage.startswith(first.item.passage)
    question_calls = [c for c in gen.calls if c[0] == "ext_question"]
    _, examples, query = question_calls[0]
    assert query["original_question"].startswith(SVAMP.passage)
    assert query["original_answer"] == SVAMP.answer
    assert query["step"] == added_lines(SVAMP.answer, query["answer"])
    assert str(query["operand"]) in query["answer"]
    # one demo, the one whose step uses the same operation as the new step
    [demo] = examples
    assert demo in QUESTION_DEMOS and demo["step"].split()[-2] == first.operation["op"]
    infer_calls = [c for c in gen.calls if c[0] == "ext_infer"]
    assert all(len(c[1]) == 1 and c[1][0] in infer_demos for c in infer_calls)


def test_stage3_rejects_added_sentences_without_the_number_or_a_question(sandbox):
    for written, reason in (("Then he gets some more. How many now?", QUESTION_MISSING_OPERAND),
                            ("He gets 1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 more.",
                             NOT_A_QUESTION)):
        gen = Extending(written)
        env = env_for(gen, sandbox, templates=TEMPLATES, retries=1)
        report = augment_seed(env, APPLES, stages=(3,))
        assert report.accepted == [] and {r.reason for r in report.rejected} == {reason}
        assert not any(c[0] == "ext_infer" for c in gen.calls)


class FakeLLM:
    def __init__(self):
        self.examples = []

    def run(self, template, examples, query, **kw):
        self.examples.append(examples)
        from types import SimpleNamespace
        return SimpleNamespace(text="x")


def test_generator_shows_chosen_demos_but_not_foreign_examples():
    from app.llm import prompts

    demos = prompts.load("augment_answer_extend").demos
    llm = FakeLLM()
    gen = LLMGenerator(llm, temperature=0.8, seed=0)
    gen.generate("augment_answer_extend", [demos[1]], {"question": "q"}, attempt=0)
    gen.generate("augment_answer_extend", [{"question": "mine", "answer": "ans = 1"}],
                 {"question": "q"}, attempt=0)
    gen.generate("answer_generator", [{"question": "mine", "answer": "ans = 1"}],
                 {"question": "q"}, attempt=0)
    assert llm.examples == [[demos[1]], [], [{"question": "mine", "answer": "ans = 1"}]]
