"""POST /v1/augment end to end: a job run by a real worker loop, the real sandbox and embedder,
and a scripted LLM (the embedded model's own run is in test_augment_embedded.py)."""

from __future__ import annotations

import re
import threading
import time
from types import SimpleNamespace

import pytest

from app.job_kinds import register_job_kinds
from app.jobs.states import TERMINAL_STATES
from app.jobs.worker import Worker
from app.llm import LLMProvider
from app.services import build_services

SEEDS = [
    {"question": "Sam has 5 apples and buys 3 more. How many apples does he have?",
     "answer": "apples = 5\nbought = 3\nans = apples + bought"},
    {"question": "A box holds 6 eggs. How many eggs are in 4 boxes?",
     "answer": "eggs_per_box = 6\nboxes = 4\nans = eggs_per_box * boxes"},
]


class ScriptedLLM:
    """Stands in for app.llm.LLM: rephrases by a fixed prefix (numbers kept), infers the
    original program back, and for stage 3 adds a sentence stating the new number (or, with the
    whole-problem template, states every number of the program)."""

    def __init__(self, gate: threading.Event | None = None):
        self.calls = 0
        self.gate = gate
        self.entered = threading.Event()
        self.programs: dict[str, str] = {}

    def run(self, template, examples, query, **kwargs):
        self.calls += 1
        self.entered.set()
        if self.gate is not None:
            self.gate.wait(30)
        if template in ("question_rephraser", "augment_rephrase"):
            text = "In other words: " + query["question"]
        elif template in ("answer_inferrer", "augment_answer_reworded", "augment_answer_extend"):
            text = next((program for written, program in self.programs.items()
                         if query["question"].endswith(written)), query["original_answer"])
        elif template == "answer_generator":
            text = "ans = 0"     # never consistent: stage 2 is rejected with its reason
        elif template in ("question_generator", "augment_question_from_program"):
            numbers = re.findall(r"\d+", query["answer"])
            text = f"Take {', '.join(numbers)} in turn (no. {len(self.programs)}). What is ans?"
            self.programs[text] = query["answer"]
        elif template == "augment_question_extend":     # adds a sentence to the problem
            text = f"Then add {query['operand']} (no. {len(self.programs)}). What is ans?"
            self.programs[text] = query["answer"]
        else:
            raise AssertionError(template)
        return SimpleNamespace(text=text)


@pytest.fixture
def scripted():
    return {"llm": ScriptedLLM()}


def _run_worker(settings, scripted, embedder, **kw):
    """A worker loop with its own services, the scripted LLM as their LLM."""
    register_job_kinds()
    services = build_services(settings, embedder=embedder, llm=LLMProvider.of(scripted["llm"]))
    worker = Worker(services.queue, poll_s=0.05, services=services, **kw)
    thread = threading.Thread(target=worker.run, kwargs={"stop_when_idle": True}, daemon=True)
    thread.start()
    return worker, thread, services


def _job(client, job_id, until=TERMINAL_STATES, timeout_s=120):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = client.get(f"/v1/jobs/{job_id}").json()
        if job["status"] in until:
            return job
        time.sleep(0.1)
    raise AssertionError(f"job {job_id} still {job['status']}")


@pytest.fixture
def math_sandbox(client):
    assert client.post("/v1/pools", json={"name": "m", "domain": "math"}).status_code == 201
    r = client.post("/v1/pools/m/examples", json={"examples": SEEDS})
    assert r.status_code == 201, r.text
    return [e["id"] for e in r.json()["created"]]


def _augmented(client):
    return client.get("/v1/pools/m/examples", params={"origin": "augmented", "limit": 500}).json()["items"]


def test_augment_job_stores_accepted_examples_with_lineage(client, settings, math_sandbox, scripted, embedder):
    r = client.post("/v1/augment", json={"pool": "m", "stages": [1, 2, 3], "iterations": 2,
                                         "retries": 1})
    assert r.status_code == 202, r.text
    assert r.headers["location"] == f"/v1/jobs/{r.json()['id']}"
    assert r.json()["kind"] == "augment"
    _, thread, services = _run_worker(settings, scripted, embedder)
    job = _job(client, r.json()["id"])
    thread.join(30)
    services.close()
    assert job["status"] == "succeeded", job["error"]
    # Stage 2 fails every try at the refined question, then every try at the seed's own.
    assert job["progress"] == {"examples_done": 2, "examples_total": 2, "accepted": 6,
                               "rejected": 8, "skipped": 0,
                               "llm_calls": job["result"]["counts"]["llm_calls"]}
    result = job["result"]
    assert {r["reason"] for r in result["rejected"]} == {"output_mismatch"}
    assert all(r["stage"] == 2 for r in result["rejected"])
    assert sorted(r["question"] for r in result["rejected"]) == sorted(
        q for s in SEEDS for q in [s["question"], "In other words: " + s["question"]] * 2)

    stored = {e["id"]: e for e in _augmented(client)}
    assert sorted(stored) == sorted(a["id"] for a in result["accepted"])
    for a in result["accepted"]:
        e = stored[a["id"]]
        assert e["origin"] == "augmented" and e["stage"] == a["stage"]
        assert e["embedding"]["dim"] > 0 and e["complexity"] == e["answer"].count("\n")
        # stage 1 hangs off its seed, stage 3 iteration 1 off stage 1, iteration 2 off 1
        if e["stage"] == 1:
            assert e["parent_id"] in math_sandbox and e["iteration"] == 0
        else:
            parent = stored[e["parent_id"]]
            assert (parent["stage"], parent["iteration"]) in ((1, 0), (3, e["iteration"] - 1))
        # what is stored re-executes to its expected output
        run = client.post("/v1/execute", json={"code": e["answer"], "expected": e["expected_output"]})
        assert run.json()["correct"] is True
    # rejected candidates are not stored
    answers = {e["answer"] for e in stored.values()}
    assert all(r.get("answer") not in answers for r in result["rejected"])


def test_rerun_stores_nothing_twice(client, settings, math_sandbox, scripted, embedder):
    ids = []
    for _ in range(2):
        r = client.post("/v1/augment", json={"pool": "m", "stages": [1], "retries": 0})
        _, thread, services = _run_worker(settings, scripted, embedder)
        job = _job(client, r.json()["id"])
        thread.join(30)
        services.close()
        assert job["status"] == "succeeded"
        ids.append(job["result"]["counts"])
    assert ids[0]["created"] == 2 and ids[1]["created"] == 0 and ids[1]["already_stored"] == 2
    assert len(_augmented(client)) == 2


def test_cancel_stops_the_job(client, settings, math_sandbox, scripted, embedder):
    gate = threading.Event()
    scripted["llm"] = ScriptedLLM(gate)
    r = client.post("/v1/augment", json={"pool": "m"})
    _, thread, services = _run_worker(settings, scripted, embedder, lease_s=0.6)
    try:
        assert scripted["llm"].entered.wait(60)
        assert client.post(f"/v1/jobs/{r.json()['id']}/cancel").status_code == 200
        time.sleep(0.5)        # the heartbeat passes the cancel to the handler
        gate.set()
        job = _job(client, r.json()["id"])
    finally:
        gate.set()
        thread.join(30)
        services.close()
    assert job["status"] == "cancelled"
    assert scripted["llm"].calls == 1


def test_bad_requests_are_4xx_naming_the_field(client, math_sandbox):
    r = client.post("/v1/augment", json={"pool": "nope"})
    assert r.status_code == 404 and "nope" in r.text
    r = client.post("/v1/augment", json={"pool": "m", "example_ids": [999999]})
    assert r.status_code == 422 and "example_ids" in r.text
    r = client.post("/v1/augment", json={"pool": "m", "iterations": 1000})
    assert r.status_code == 422 and "iterations" in r.text
    r = client.post("/v1/augment", json={"pool": "m", "stages": [4]})
    assert r.status_code == 422 and "stages" in r.text


def test_the_math_bench_pool_is_augmented_once_and_then_reused(settings, scripted, embedder, tmp_path):
    """`exemplar bench math`'s pool: PoT's prompts, one augmentation run through the same
    service as the job, then reused; a pool file rebuilds it without the LLM."""
    from pathlib import Path

    from app.evaluation import bench_pool

    data = Path(__file__).resolve().parents[2] / "data" / "bench"
    logs: list[str] = []
    with build_services(settings, embedder=embedder, llm=LLMProvider.of(scripted["llm"])) as services:
        name = f"bench-aug-{services.settings.database.url[:5]}-{time.monotonic_ns()}"
        first = bench_pool.ensure_math_pool(services, "svamp", name, data, stages=(1,), log=logs.append)
        assert first["augmentation"]["counts"]["accepted"] >= 1, first
        assert first["counts"]["augmented"] == first["augmentation"]["counts"]["accepted"]
        calls = scripted["llm"].calls
        again = bench_pool.ensure_math_pool(services, "svamp", name, data, stages=(1,), log=logs.append)
        assert again["augmentation"] is None and scripted["llm"].calls == calls
        exported = bench_pool.export_pool(services, name, tmp_path / "pool.jsonl")
        copy = bench_pool.ensure_math_pool(services, "svamp", name + "-copy", data,
                                           pool_file=tmp_path / "pool.jsonl", log=logs.append)
        assert scripted["llm"].calls == calls
        assert copy["counts"] == first["counts"] and sum(copy["counts"].values()) == exported
    assert any("augmenting" in line for line in logs)
