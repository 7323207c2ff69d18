"""POST /v1/solve on a tabletop pool: the whole solve runs as a `solve` job in a real
`exemplar worker` (selection, the LLM calls, the simulator, the task's check). The LLM is a
scripted OpenAI-compatible server: its completions are the robot programs; the episodes and
the check are real."""

from __future__ import annotations

import json
from pathlib import Path

import httpx
import pytest

from app.tabletop.tasks import fill_program, task_from_spec

SEEDS = Path(__file__).resolve().parents[3] / "app" / "seeds" / "tabletop.jsonl"
PROGRAMS = Path(__file__).resolve().parents[2] / "data" / "tabletop_programs"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
TASK = {"template": "pick_place", "seed": 3}


@pytest.fixture
def fake_llm(fake_llm_server, monkeypatch):
    """The scripted server as the LLM of the app and of the workers (set before both start)."""
    monkeypatch.setenv("EXEMPLAR_LLM_BASE_URL", fake_llm_server.base_url)
    monkeypatch.setenv("EXEMPLAR_LLM_MODEL", "fake-model")
    monkeypatch.setenv("EXEMPLAR_JOB_WAIT_TIMEOUT_S", "300")
    return fake_llm_server


def test_a_tabletop_solve_retries_a_crash_in_the_worker_and_passes_the_check(fake_llm, live_url, workers):
    fake_llm_server = fake_llm
    workers.start(lease_s=30)
    http = httpx.Client(base_url=live_url, timeout=300)
    assert http.post("/v1/pools", json={"name": "robot", "domain": "tabletop",
                                        "prompt_format": "cap"}).status_code == 201
    seeds = [json.loads(line) for line in SEEDS.read_text().splitlines() if line.strip()]
    assert http.post("/v1/pools/robot/examples", json={"examples": [
        {"question": s["question"], "answer": s["answer"]} for s in seeds]}).status_code == 201

    task = task_from_spec(TASK)
    correct = fill_program((PROGRAMS / "pick_place.py").read_text(), task)
    crashing = f"target = get_obj_pos(no_such_name)\n{correct}"
    fake_llm_server.reply(crashing, correct)

    queued = http.post("/v1/solve", json={"pool": "robot", "task": TASK, "strategy": "fixed",
                                          "retries": 1})
    assert queued.status_code == 202, queued.text
    job_id = queued.json()["id"]
    assert queued.json()["kind"] == "solve" and queued.headers["location"] == f"/v1/jobs/{job_id}"
    job = http.get(f"/v1/jobs/{job_id}", params={"wait_s": 300}).json()
    assert job["status"] == "succeeded", job

    # ?wait=true answers with the finished solve itself
    fake_llm_server.reply(crashing, correct)  # (cached by the LLM layer; kept for a cache miss)
    r = http.post("/v1/solve", params={"wait": "true", "wait_s": 300},
                  json={"pool": "robot", "task": TASK, "strategy": "fixed", "retries": 1})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["domain"] == "tabletop" and body["job_id"] and body["question"] == task["query"]
    first, second = body["tries"]
    assert first["error"]["type"] == "NameError" and first["success"] is False
    assert first["failure"].startswith("NameError")
    assert second["failure"] is None and second["success"] is True and second["error"] is None
    assert body["ok"] and body["success"] is True and body["code"].strip() == correct.strip()
    assert second["prompt_added"].startswith(crashing.rstrip() + "\n# Error: NameError")
    assert second["prompt_added"].endswith("# Fixed code for the same instruction.\n")
    assert body["prompt"].endswith(task["query"] + "\n")
    assert f"\n{seeds[0]['question']}\n" in body["prompt"]  # CaP's own layout, not "# objects = ..."
    assert len(body["examples"]) == len(seeds)
    assert [a["held"] for a in second["episode"]["actions"]] == [task["attributes"]["block"]]
    assert [(s["step"], s["attempt"]) for s in body["steps"]] == [
        ("features", 0), ("generation", 1), ("execution", 1), ("retry", 2), ("execution", 2)]
    assert body["steps"][0]["llm_calls"] == 0  # fixed makes no feature call
    assert body["steps"][1]["cached_calls"] == 1  # the first solve's completion, from the LLM cache
    assert {r["name"] for r in body["renders"]} == {"try2_before", "try2_after"}
    for render in body["renders"]:
        png = http.get(render["url"])
        assert png.status_code == 200 and png.content.startswith(PNG_MAGIC)
