"""A real PoT GSM8K pool on SQLite with the real embedder: the 9 PoT seeds plus two augmented
copies of each (a lightly rephrased question with renamed variables, and the question with a
trailing instruction), written through the example service like any client's examples."""

from __future__ import annotations

import json
import re

import pytest

from app.config import get_settings

SHARED_DATA = get_settings().paths.data_dir
POT_PROMPTS = SHARED_DATA / "pot" / "gsm8k_prompts.jsonl"
GSM8K_TEST = SHARED_DATA / "gsm8k" / "test.jsonl"
PROMPT_TEST_INDICES = {0, 1, 2, 4, 5, 12, 19, 97, 1001}  # the 9 PoT examples are test questions


def rename_variables(code: str) -> str:
    names = sorted(set(re.findall(r"\b([a-z_][a-z_0-9]*)\s*=", code)) - {"ans"}, key=len, reverse=True)
    for name in names:
        code = re.sub(rf"\b{name}\b", f"{name}_v2", code)
    return code


def augmented_copies(seed: dict) -> list[dict]:
    return [
        {"question": "Here is a word problem. " + seed["question"], "answer": rename_variables(seed["answer"]),
         "stage": 1},
        {"question": seed["question"].replace("  ", " ") + " Answer with a number.",
         "answer": seed["answer"] + "\n", "stage": 2},
    ]


@pytest.fixture(scope="module")
def gsm8k_pool(tmp_path_factory, embedder):
    """(sessionmaker, pool name, {example id: family id}) with seeds and augmented copies."""
    from app.examples import store as examples
    from app.examples.schemas import ExampleIn, PoolIn
    from app.store.db import make_engine, make_sessionmaker
    from app.store.migrate import upgrade

    if not POT_PROMPTS.exists():
        pytest.skip(f"{POT_PROMPTS} not found")
    url = f"sqlite:///{tmp_path_factory.mktemp('select') / 'select.db'}"
    upgrade(url)
    engine = make_engine(url)
    sessions = make_sessionmaker(engine)
    seeds = [json.loads(line) for line in POT_PROMPTS.read_text().splitlines() if line.strip()]
    family: dict[int, int] = {}
    with sessions() as session:
        pool = examples.create_pool(session, PoolIn(name="gsm8k-pot", domain="math"))
        created = examples.add_examples(
            session, pool, [ExampleIn(question=s["question"], answer=s["answer"]) for s in seeds], embedder
        ).created
        copies = []
        for seed, row in zip(seeds, created):
            family[row.id] = row.id
            for copy in augmented_copies(seed):
                copies.append(ExampleIn(question=copy["question"], answer=copy["answer"], origin="augmented",
                                        parent_id=row.id, stage=copy["stage"]))
        for row in examples.add_examples(session, pool, copies, embedder).created:
            family[row.id] = row.parent_id
        session.commit()
    yield sessions, "gsm8k-pot", family
    engine.dispose()


@pytest.fixture(scope="module")
def test_questions() -> list[str]:
    lines = GSM8K_TEST.read_text().splitlines()
    return [json.loads(line)["question"] for i, line in enumerate(lines) if i not in PROMPT_TEST_INDICES][:80]
