"""Issue 7's done-when: the embedded Gemma 3 270M augments the built-in math pool and the PoT
SVAMP prompts (every seed of both); every stored example re-executes to its expected output, no
rejected candidate is stored, and every stage accepts at least one example.

The model is tiny, so retries sample (temperature, seeded) and the run is bounded: the number of
LLM calls is asserted below. One run serves every test of this module (SQLite only: the
backends are covered by test_augment_api.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from sqlalchemy import select

from app.augmentation.adapters import LLMGenerator, SandboxExecutor
from app.augmentation.run import augment_pool
from app.augmentation.schemas import AugmentIn
from app.config import PROJECT_ROOT, get_settings
from app.core.answers import answers_match
from app.core.augmentation import Item, problem_text
from app.examples.schemas import ExampleIn, PoolIn
from app.examples.store import add_examples, create_pool
from app.llm import LLM, MemoryLLMStore, OpenAICompatClient
from app.sandbox import Sandbox
from app.store.db import make_engine, make_sessionmaker
from app.store.migrate import upgrade
from app.store.models import Example

# One module-wide run of the tiny model on 2 CPU cores takes minutes, past the suite's default.
pytestmark = pytest.mark.timeout(2400)

RETRIES = 2
ITERATIONS = 1
SEEDS_PER_POOL = 8     # every seed: the math pool has 8, the SVAMP prompts 7
# The worst case: stage 1 and stage 3 take 2 calls a try, stage 2 one (its tries run twice when
# the refined question's all fail: then the seed's own question is answered); 3 tries each.
MAX_LLM_CALLS = 2 * SEEDS_PER_POOL * (RETRIES + 1) * (2 + 2 + 2 * ITERATIONS)


def _records(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


@pytest.fixture(scope="module")
def run(embedded_llm_server, embedder, tmp_path_factory):
    url = f"sqlite:///{tmp_path_factory.mktemp('augment') / 'exemplar.db'}"
    upgrade(url)
    engine = make_engine(url)
    sessions = make_sessionmaker(engine)
    data_dir = Path(get_settings().paths.data_dir)
    pools = {
        "math": [ExampleIn(question=r["question"], answer=r["answer"],
                           expected_output=r.get("expected_output"))
                 for r in _records(PROJECT_ROOT / "app" / "seeds" / "math.jsonl")],
        "svamp": [ExampleIn(question=r["question"], answer=r["answer"], passage=r["passage"])
                  for r in _records(data_dir / "pot" / "svamp_prompts.jsonl")],
    }
    chosen = {}
    with sessions() as session:
        for name, items in pools.items():
            pool = create_pool(session, PoolIn(name=name, domain="math",
                                               prompt_format="pot" if name == "math" else "pot_passage"))
            created = add_examples(session, pool, items, embedder).created
            chosen[name] = [e.id for e in created[:SEEDS_PER_POOL]]
        session.commit()
    client = OpenAICompatClient(embedded_llm_server.base_url, timeout_s=300, max_concurrency=1,
                                retries=1)
    llm = LLM(client, model=embedded_llm_server.model, store=MemoryLLMStore(),
              dialect=embedded_llm_server.dialect)
    results = {}
    with Sandbox(workers=1) as sandbox:
        for name in pools:
            generator = LLMGenerator(llm, temperature=0.8, seed=0, tag=f"test:{name}")
            results[name] = augment_pool(
                sessions, AugmentIn(pool=name, example_ids=chosen[name], stages=[1, 2, 3],
                                    iterations=ITERATIONS, retries=RETRIES),
                generator=generator, executor=SandboxExecutor(sandbox), embedder=embedder,
                threshold=0.6, seed=0).as_json()
        with sessions() as session:
            stored = list(session.scalars(select(Example).where(Example.origin == "augmented")))
            session.expunge_all()
        reruns = [sandbox.run(e.answer, timeout_s=5) for e in stored]
    llm.close()
    engine.dispose()
    return {"results": results, "stored": stored, "reruns": reruns, "llm_calls": llm.counters}


def _item(e: Example) -> Item:
    return Item(e.question, e.answer, e.passage)


def _accepted_stages(run) -> set[int]:
    return {a["stage"] for r in run["results"].values() for a in r["accepted"]}


def test_stage1_accepts_at_least_one_example(run):
    assert 1 in _accepted_stages(run), {n: r["counts"] for n, r in run["results"].items()}


def test_stage3_accepts_at_least_one_example(run):
    assert 3 in _accepted_stages(run), {n: r["counts"] for n, r in run["results"].items()}


# Stage 2's Answer Generator must solve the problem from other seeds, which the 270M model does
# for few: here the greedy first try for the train problem (math) and the chickens (SVAMP), in
# every run measured; the seed-question fallback (app.core.augmentation.augment_seed) is what
# keeps the first when stage 1 rewords it. test_llm_calls_stay_bounded prints each stage's count.
def test_stage2_accepts_at_least_one_example(run):
    assert 2 in _accepted_stages(run), {n: r["counts"] for n, r in run["results"].items()}


def test_every_stored_example_reexecutes_to_its_expected_output(run):
    assert run["stored"]
    for example, rerun in zip(run["stored"], run["reruns"]):
        assert rerun.error is None, (example.answer, rerun.error)
        assert answers_match(rerun.ans, example.expected_output), (example.answer, rerun.ans)
        assert example.parent_id is not None and example.stage in (1, 2, 3)


def test_no_rejected_candidate_is_stored(run):
    stored = {(problem_text(_item(e)), e.answer) for e in run["stored"]}
    for result in run["results"].values():
        for r in result["rejected"]:
            if r.get("question") and r.get("answer") and r["reason"] != "same_as_source":
                assert (r["question"], r["answer"]) not in stored, r
    accepted_ids = {a["id"] for r in run["results"].values() for a in r["accepted"]}
    assert {e.id for e in run["stored"]} == accepted_ids


def test_llm_calls_stay_bounded(run):
    calls = sum(r["counts"]["llm_calls"] for r in run["results"].values())
    assert 0 < calls <= MAX_LLM_CALLS
    for result in run["results"].values():
        by_stage = {stage: sum(a["stage"] == stage for a in result["accepted"])
                    for stage in (1, 2, 3)}
        print(result["pool"], "accepted by stage", by_stage, result["counts"],
              "yield", result["yield"])
