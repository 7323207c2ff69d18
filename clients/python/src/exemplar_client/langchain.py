"""A LangChain example selector over the service (extra `langchain`):

    from langchain_core.prompts import FewShotPromptTemplate, PromptTemplate
    from exemplar_client import ExemplarClient
    from exemplar_client.langchain import ExemplarExampleSelector

    selector = ExemplarExampleSelector(ExemplarClient(api_key="exk_..."), pool="gsm8k",
                                       strategy="scheme1", max_examples=4)
    prompt = FewShotPromptTemplate(
        example_selector=selector,
        example_prompt=PromptTemplate.from_template("Q: {question}\\nA: {answer}"),
        suffix="Q: {question}\\nA:", input_variables=["question"])
    prompt.format(question="A shop sells 12 pens a day for 5 days. How many pens?")

Each `select_examples` is one POST /v1/select with the input's question (and passage, when
`passage_key` names one), with any strategy and knobs of /v1/select; the examples come back
in the service's prompt order as {input_key: question, output_key: answer} (plus `passage`,
`id`, `score` under `extra_keys`). `add_example` stores one in the pool.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from langchain_core.example_selectors import BaseExampleSelector

from exemplar_client.client import AsyncExemplarClient, ExemplarClient
from exemplar_client.models import ChosenOut


class ExemplarExampleSelector(BaseExampleSelector):
    def __init__(self, client: ExemplarClient, pool: str, *, strategy: str = "scheme1",
                 input_key: str = "question", output_key: str = "answer",
                 passage_key: str | None = None, extra_keys: Sequence[str] = (),
                 async_client: AsyncExemplarClient | None = None, **knobs: Any) -> None:
        self.client = client
        self.async_client = async_client
        self.pool = pool
        self.strategy = strategy
        self.input_key = input_key
        self.output_key = output_key
        self.passage_key = passage_key
        self.extra_keys = tuple(extra_keys)
        self.knobs = knobs

    def _request(self, input_variables: dict[str, str]) -> dict[str, Any]:
        if self.input_key not in input_variables:
            raise KeyError(f"the selector reads the question from {self.input_key!r}; the prompt's "
                           f"inputs are {sorted(input_variables)}")
        body: dict[str, Any] = {"pool": self.pool, "question": input_variables[self.input_key],
                                "strategy": self.strategy, **self.knobs}
        if self.passage_key and input_variables.get(self.passage_key):
            body["passage"] = input_variables[self.passage_key]
        return body

    def _example(self, chosen: ChosenOut) -> dict[str, Any]:
        out: dict[str, Any] = {self.input_key: chosen.question, self.output_key: chosen.answer}
        if self.passage_key:
            out[self.passage_key] = chosen.passage or ""
        for key in self.extra_keys:
            out[key] = getattr(chosen, key)
        return out

    def select_examples(self, input_variables: dict[str, str]) -> list[dict[str, Any]]:
        selected = self.client.select_examples(self._request(input_variables))
        return [self._example(e) for e in selected.examples]

    async def aselect_examples(self, input_variables: dict[str, str]) -> list[dict[str, Any]]:
        if self.async_client is None:
            return await super().aselect_examples(input_variables)
        selected = await self.async_client.select_examples(self._request(input_variables))
        return [self._example(e) for e in selected.examples]

    def add_example(self, example: dict[str, str]) -> int | None:
        """Store the example in the pool (a seed); its id, or None when the pool had it."""
        record: dict[str, Any] = {"question": example[self.input_key],
                                  "answer": example[self.output_key]}
        if self.passage_key and example.get(self.passage_key):
            record["passage"] = example[self.passage_key]
        added = self.client.add_examples(self.pool, [record])
        return added.created[0].id if added.created else None
