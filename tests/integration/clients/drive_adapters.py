"""Run inside a venv that has `pip install ./clients/python[langchain,dspy]` and nothing of the
service: the client, the LangChain selector in a FewShotPromptTemplate and the DSPy module
against a server. `python drive_adapters.py BASE_URL` with EXEMPLAR_API_KEY set; prints one
JSON line of what it saw, exits non-zero on the first failed check."""

from __future__ import annotations

import json
import sys

import dspy
import exemplar_client
from dspy.utils import DummyLM
from exemplar_client import ExemplarClient, NotFoundError
from exemplar_client.dspy import ExemplarDemos, ExemplarFewShot
from exemplar_client.langchain import ExemplarExampleSelector
from langchain_core.prompts import FewShotPromptTemplate, PromptTemplate

EXAMPLES = [
    {"question": "Tom has 3 apples and buys 2 more. How many apples does he have?", "answer": "ans = 3 + 2"},
    {"question": "A box holds 12 eggs. How many eggs are in 4 boxes?", "answer": "ans = 12 * 4"},
    {"question": "Sara had 20 dollars and spent 7. How much is left?", "answer": "ans = 20 - 7"},
    {"question": "A car drives 60 miles an hour for 3 hours. How far does it go?", "answer": "ans = 60 * 3"},
    {"question": "Six friends share 30 cookies equally. How many does each get?", "answer": "ans = 30 / 6"},
]


def check(ok: bool, what: str, seen: object = None) -> None:
    if not ok:
        print(f"FAILED: {what}: {seen!r}", file=sys.stderr)
        raise SystemExit(1)


def main(base_url: str) -> int:
    seen: dict[str, object] = {"module": exemplar_client.__file__}
    check("site-packages" in exemplar_client.__file__, "the client is the installed package", seen)
    client = ExemplarClient(base_url)  # the key from EXEMPLAR_API_KEY
    client.create_pool(name="adapters", domain="math")
    client.add_examples("adapters", EXAMPLES)
    try:
        client.get_pool("no-such-pool")
        check(False, "a missing pool raises")
    except NotFoundError as exc:
        check(exc.field == "pool" or "no-such-pool" in exc.detail, "NotFoundError carries detail", exc.detail)

    # LangChain: the selector inside a FewShotPromptTemplate, any strategy
    for strategy in ("scheme1", "top_k", "fixed"):
        selector = ExemplarExampleSelector(client, "adapters", strategy=strategy, exact_k=2,
                                           weights={"concept": 0, "similarity": 0})
        prompt = FewShotPromptTemplate(
            example_selector=selector,
            example_prompt=PromptTemplate.from_template("Question: {question}\n{answer}"),
            suffix="Question: {question}\n", input_variables=["question"])
        text = prompt.format(question="A crate holds 9 melons. How many melons are in 3 crates?")
        shots = [e for e in EXAMPLES if f"Question: {e['question']}\n{e['answer']}" in text]
        check(len(shots) == 2, f"{strategy}: the prompt has the selected examples", text)
        if strategy == "fixed":  # the pool's seeds in pool order, cut at exact_k
            check(shots == EXAMPLES[:2], "fixed: the first seeds", shots)
        check(text.rstrip().endswith("How many melons are in 3 crates?"), "the question ends the prompt", text)
        seen[f"langchain_{strategy}"] = [e["answer"] for e in shots]
    check("ans = 12 * 4" in seen["langchain_top_k"], "top_k picks the crate-like example", seen)
    added = ExemplarExampleSelector(client, "adapters").add_example(
        {"question": "A farmer has 7 cows and buys 5. How many cows?", "answer": "ans = 7 + 5"})
    check(isinstance(added, int), "add_example stores the example", added)

    # DSPy: demos filled from the pool for each question; the dummy LM answers from a demo
    # that matches the question (follow_examples), so the answer proves the demos are there.
    lm = DummyLM([{"answer": "no demo matched"}] * 4, follow_examples=True)
    dspy.configure(lm=lm)
    program = ExemplarFewShot(pool="adapters", strategy="top_k", client=client, exact_k=3).compile(
        dspy.Predict("question -> answer"))
    check(isinstance(program, ExemplarDemos), "compile wraps the program", type(program))
    asked = EXAMPLES[3]["question"]
    answer = program(question=asked).answer
    demos = program.program.predictors()[0].demos
    check(len(demos) == 3 and any(d.question == asked for d in demos), "demos come from the pool",
          [d.question for d in demos])
    check(answer == EXAMPLES[3]["answer"], "the LM saw the pool's demo for the question", answer)
    other = program(question=EXAMPLES[1]["question"]).answer
    check(other == EXAMPLES[1]["answer"], "demos change with the question", other)
    static = ExemplarFewShot(pool="adapters", strategy="fixed", client=client).compile(
        dspy.Predict("question -> answer"), trainset=[dspy.Example(question="anything").with_inputs("question")])
    check(not isinstance(static, ExemplarDemos) and len(static.predictors()[0].demos) == 6,
          "fixed fills the demos once", static)
    seen["dspy_demos"] = [d.answer for d in demos]
    print(json.dumps(seen))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1]))
