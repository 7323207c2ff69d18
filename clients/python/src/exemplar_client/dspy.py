"""DSPy few-shot demos from a pool (extra `dspy`):

    import dspy
    from exemplar_client import ExemplarClient
    from exemplar_client.dspy import ExemplarFewShot

    program = dspy.Predict("question -> answer")
    optimizer = ExemplarFewShot(pool="gsm8k", strategy="scheme1", client=ExemplarClient())
    compiled = optimizer.compile(program)            # no trainset needed: the pool is it
    compiled(question="A shop sells 12 pens a day for 5 days. How many pens?")

`compile` returns the program wrapped in `ExemplarDemos`: on every call it asks the service
for the examples that fit this call's question (POST /v1/select with the strategy and knobs)
and sets them as the `demos` of each of the program's predictors, as dspy.Example objects with
the input field (`question`) and the output field (`answer`), then runs the program. With
`strategy="fixed"` or `"all"` the demos do not depend on the question; `compile(student,
trainset=[...])` then fills them once, from the first trainset example's question, and leaves
the program unwrapped. A call changes the wrapped program's demos: give each thread its own
compiled program.
"""

from __future__ import annotations

from typing import Any

import dspy
from dspy.teleprompt import Teleprompter

from exemplar_client.client import ExemplarClient

STATIC_STRATEGIES = frozenset({"fixed", "all"})


class ExemplarFewShot(Teleprompter):
    def __init__(self, pool: str, *, strategy: str = "scheme1", client: ExemplarClient | None = None,
                 input_field: str = "question", output_field: str = "answer",
                 passage_field: str | None = None, **knobs: Any) -> None:
        super().__init__()
        self.pool = pool
        self.strategy = strategy
        self.client = client or ExemplarClient()
        self.input_field = input_field
        self.output_field = output_field
        self.passage_field = passage_field
        self.knobs = knobs

    def demos_for(self, question: str, passage: str | None = None) -> list[dspy.Example]:
        """The pool's examples for `question`, in the service's prompt order."""
        body: dict[str, Any] = {"pool": self.pool, "question": question, "strategy": self.strategy,
                                **self.knobs}
        if passage:
            body["passage"] = passage
        selected = self.client.select_examples(body)
        demos = []
        for chosen in selected.examples:
            fields = {self.input_field: chosen.question, self.output_field: chosen.answer}
            if self.passage_field:
                fields[self.passage_field] = chosen.passage or ""
            demos.append(dspy.Example(**fields).with_inputs(
                *[f for f in (self.input_field, self.passage_field) if f]))
        return demos

    def compile(self, student: dspy.Module, *, trainset: list[dspy.Example] | None = None,
                **kwargs: Any) -> dspy.Module:
        program = student.reset_copy()
        if self.strategy in STATIC_STRATEGIES and trainset:
            first = trainset[0]
            fill_demos(program, self.demos_for(first[self.input_field],
                                               first.get(self.passage_field) if self.passage_field else None))
            return program
        return ExemplarDemos(program, self)


class ExemplarDemos(dspy.Module):
    """`program` with its predictors' demos chosen by the service for each call's question."""

    def __init__(self, program: dspy.Module, optimizer: ExemplarFewShot) -> None:
        super().__init__()
        self.program = program
        self.optimizer = optimizer

    def forward(self, **inputs: Any) -> Any:
        opt = self.optimizer
        if opt.input_field not in inputs:
            raise KeyError(f"ExemplarDemos reads the question from {opt.input_field!r}; got "
                           f"{sorted(inputs)}")
        passage = inputs.get(opt.passage_field) if opt.passage_field else None
        fill_demos(self.program, opt.demos_for(inputs[opt.input_field], passage))
        return self.program(**inputs)


def fill_demos(program: dspy.Module, demos: list[dspy.Example]) -> None:
    for _name, predictor in program.named_predictors():
        predictor.demos = list(demos)
