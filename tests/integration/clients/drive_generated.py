"""A user's whole flow through a client that openapi-python-client generated from openapi.yaml
(nothing of this project in the venv): `python drive_generated.py BASE_URL PACKAGE_DIR` with
EXEMPLAR_API_KEY set. Every answer must parse into its documented model (the generated client
raises on a status the document does not list); prints one JSON line of what it saw."""

from __future__ import annotations

import importlib
import io
import json
import os
import sys
from pathlib import Path
from typing import Any

import httpx

SEEDS = [("Tom has 3 apples and buys 2 more. How many apples?", "ans = 3 + 2"),
         ("A box holds 12 eggs. How many eggs are in 4 boxes?", "ans = 12 * 4"),
         ("Sara had 20 dollars and spent 7. How much is left?", "ans = 20 - 7")]
IMPORTED = [("A car drives 60 miles an hour for 3 hours. How far?", "ans = 60 * 3"),
            ("Six friends share 30 cookies. How many each?", "ans = 30 / 6")]


def main(base_url: str, package_dir: str) -> int:
    path = Path(package_dir)
    sys.path.insert(0, str(path.parent))
    pkg = path.name

    def load(name: str) -> Any:
        return importlib.import_module(f"{pkg}.{name}")

    M = load("models")
    client = load("client").AuthenticatedClient(base_url=base_url, token=os.environ["EXEMPLAR_API_KEY"],
                                                raise_on_unexpected_status=True,
                                                timeout=httpx.Timeout(300.0))
    seen: dict[str, Any] = {}

    def call(module: str, want: type, status: int, **kwargs: Any) -> Any:
        response = load(f"api.{module}").sync_detailed(client=client, **kwargs)
        if response.status_code != status or not isinstance(response.parsed, want):
            raise SystemExit(f"{module}: HTTP {response.status_code}, parsed {type(response.parsed)}: "
                             f"{response.content[:800]!r}")
        return response.parsed

    call("health.get_health", M.AliveOut, 200)
    pool = call("pools.create_pool", M.PoolOut, 201, body=M.PoolIn.from_dict({"name": "flow", "domain": "math"}))
    seen["pool"] = pool.name
    added = call("examples.add_examples", M.AddExamplesOut, 201, name="flow", body=M.ExampleBatchIn.from_dict(
        {"examples": [{"question": q, "answer": a} for q, a in SEEDS]}))
    jsonl = "\n".join(json.dumps({"question": q, "answer": a}) for q, a in IMPORTED).encode()
    imported = call("pools.import_examples", M.ImportOut, 200, name="flow",
                    body=load("types").File(payload=io.BytesIO(jsonl), file_name="more.jsonl"))
    seen["examples"] = [len(added.created), imported.created]
    page = call("examples.list_examples", M.ExamplePage, 200, name="flow", limit=2)
    ids = [e.id for e in page.items]
    while page.next_cursor:
        page = call("examples.list_examples", M.ExamplePage, 200, name="flow", limit=2, cursor=page.next_cursor)
        ids += [e.id for e in page.items]
    assert len(ids) == 5, ids
    call("examples.get_example", M.ExampleOut, 200, name="flow", example_id=ids[0])
    call("pools.get_pool", M.PoolOut, 200, name="flow")
    call("pools.list_pools", M.PoolList, 200)
    missing = call("pools.get_pool", M.ErrorOut, 404, name="nope")
    seen["missing"] = missing.detail

    question = "A shop sells 12 pens a day for 5 days. How many pens?"
    no_llm = {"concept": 0, "similarity": 0}
    chosen = call("select.select_examples", M.SelectOut, 200, body=M.SelectIn.from_dict(
        {"pool": "flow", "question": question, "weights": no_llm, "exact_k": 2}))
    batch = call("select.select_examples_batch", M.SelectBatchOut, 200, body=M.SelectBatchIn.from_dict(
        {"pool": "flow", "questions": [{"question": question}, {"question": "How many eggs?"}],
         "weights": no_llm, "exact_k": 2}))
    assert [e.id for e in batch.results[0].examples] == [e.id for e in chosen.examples]
    seen["select"] = [e.id for e in chosen.examples]

    ran = call("execute.execute_program", M.ExecuteOut, 200,
               body=M.ExecuteIn.from_dict({"kind": "python", "code": "ans = 12 * 5", "expected": 60}))
    assert ran.correct is True, ran
    job = load("api.execute.execute_program").sync_detailed(
        client=client, wait=True, wait_s=120.0, body=M.TabletopExecuteIn.from_dict({
            "kind": "tabletop", "code": "put_first_on_second('red block', 'blue bowl')",
            "scene": {"objects": ["red block", "blue bowl"], "seed": 1}}))
    if job.status_code not in (201, 202) or not isinstance(job.parsed, M.JobOut):
        raise SystemExit(f"tabletop execute: HTTP {job.status_code} {job.content[:500]!r}")
    finished = job.parsed
    while finished.status.value not in ("succeeded", "failed", "cancelled"):
        finished = call("jobs.get_job", M.JobOut, 200, job_id=finished.id, wait_s=120.0)
    seen["tabletop"] = {"status": finished.status.value, "images": [i.name for i in finished.images]}
    assert finished.status.value == "succeeded", finished.to_dict()

    solved = call("solve.solve_question", M.SolveOut, 200, body=M.SolveIn.from_dict(
        {"pool": "flow", "question": question, "strategy": "fixed", "expected": 60}))
    seen["solve"] = {"ans": solved.ans, "correct": solved.correct}

    reembed = call("pools.reembed_pool", M.JobOut, 202, name="flow")
    while reembed.status.value not in ("succeeded", "failed", "cancelled"):
        reembed = call("jobs.get_job", M.JobOut, 200, job_id=reembed.id, wait_s=60.0)
    jobs = call("jobs.list_jobs", M.JobList, 200)
    seen["jobs"] = sorted({j.kind for j in jobs.items})
    done = call("jobs.cancel_job", M.ErrorOut, 409, job_id=finished.id)
    assert "succeeded" in done.detail, done.detail
    call("keys.list_keys", M.KeyList, 200)
    call("llm.get_llm_stats", M.LLMStatsOut, 200)
    call("examples.delete_example", type(None), 204, name="flow", example_id=ids[-1])
    print(json.dumps(seen))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1], sys.argv[2]))
