"""Robot programs through POST /v1/execute, run by a real worker in the sandboxed simulator."""

from __future__ import annotations

import collections
from pathlib import Path

import pytest
from jobs_testing import wait_until
from sqlalchemy import select

from app.store.models import LlmCall
from app.tabletop.tasks import TEMPLATES, fill_program, task_from_spec

PROGRAMS = Path(__file__).resolve().parents[2] / "data" / "tabletop_programs"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SEEDS_PER_TEMPLATE = 10


@pytest.fixture(autouse=True)
def _long_waits(monkeypatch):
    """Episodes under load can take a while: the server takes waits of up to 120 s."""
    monkeypatch.setenv("EXEMPLAR_JOB_WAIT_TIMEOUT_S", "120")


def test_tabletop_job_end_to_end(client, workers):
    workers.start(lease_s=10)
    response = client.post("/v1/execute", params={"wait": "true", "wait_s": 120}, json={
        "kind": "tabletop",
        "code": "put_first_on_second('red block', 'blue bowl')",
        "scene": {"objects": ["red block", "blue bowl"], "seed": 1},
    })
    assert response.status_code in (201, 202)  # finished within the wait, or not yet
    job_id = response.json()["id"]
    assert response.headers["location"] == f"/v1/jobs/{job_id}"
    job = client.get(f"/v1/jobs/{job_id}", params={"wait_s": 120}).json()
    assert job["status"] == "succeeded", job
    result = job["result"]
    assert result["error"] is None and result["success"] is None  # no task, no check
    assert [a["held"] for a in result["actions"]] == ["red block"]
    block, bowl = (result["final_poses"][n]["position"] for n in ("red block", "blue bowl"))
    assert abs(block[0] - bowl[0]) < 0.06 and abs(block[1] - bowl[1]) < 0.06
    assert {i["name"] for i in job["images"]} == {"before", "after"}
    for image in job["images"]:
        png = client.get(image["url"])
        assert png.status_code == 200 and png.headers["content-type"] == "image/png"
        assert png.content.startswith(PNG_MAGIC)


def test_crashing_program_reports_error_and_line(client, workers):
    workers.start(lease_s=10)
    job_id = client.post("/v1/execute", json={
        "kind": "tabletop",
        "code": "x = get_obj_pos('red block')\ny = x / 0\nput_first_on_second('red block', y)\n"
                "z = undefined_name + 1",
        "task": {"template": "pick_place", "seed": 0},
    }).json()["id"]
    job = client.get(f"/v1/jobs/{job_id}", params={"wait_s": 120}).json()
    assert job["status"] == "succeeded"
    assert job["result"]["success"] is False
    assert job["result"]["error"]["line"] is not None


def test_endless_program_times_out_with_its_line(client, workers):
    workers.start(lease_s=10)
    response = client.post("/v1/execute", params={"wait": "true", "wait_s": 120}, json={
        "kind": "tabletop", "code": "say('start')\nwhile True:\n    x = 1\n",
        "scene": {"objects": ["red block"]}, "timeout_s": 1,
    })
    job = client.get(f"/v1/jobs/{response.json()['id']}", params={"wait_s": 120}).json()
    assert job["status"] == "succeeded"
    error = job["result"]["error"]
    assert error["type"] == "ProgramTimeout" and error["line"] in (2, 3)


def test_cancel_stops_an_episode_at_its_next_robot_action(client, workers):
    workers.start(lease_s=10)
    job_id = client.post("/v1/execute", json={
        "kind": "tabletop",
        "code": "for i in range(100):\n"
                "    put_first_on_second('red block', 'top left corner' if i % 2 else 'middle')",
        "scene": {"objects": ["red block", "blue bowl"]}, "max_actions": 100,
    }).json()["id"]
    wait_until(lambda: client.get(f"/v1/jobs/{job_id}").json()["progress"].get("actions_started", 0) >= 2,
               timeout_s=120)
    assert client.post(f"/v1/jobs/{job_id}/cancel").status_code == 200
    job = wait_until(lambda: (j := client.get(f"/v1/jobs/{job_id}").json())["status"]
                     in ("cancelled", "succeeded", "failed") and j, timeout_s=60)
    assert job["status"] == "cancelled"
    assert job["progress"]["actions_started"] < 100


def test_escape_attempt_is_stopped_by_the_sandbox(client, workers):
    workers.start(lease_s=10)
    job_id = client.post("/v1/execute", json={
        "kind": "tabletop", "code": "import os\nos.system('touch /tmp/escaped')",
        "scene": {"objects": ["red block"]},
    }).json()["id"]
    job = client.get(f"/v1/jobs/{job_id}", params={"wait_s": 120}).json()
    assert job["status"] == "succeeded"
    assert job["result"]["error"]["type"] == "SandboxViolation"
    assert job["result"]["error"]["line"] == 2


def test_child_programs_are_answered_by_the_embedded_llm(client, workers, engine, embedded_llm_env):
    workers.start(lease_s=30)
    job_id = client.post("/v1/execute", json={
        "kind": "tabletop",
        "code": "objects = get_obj_names()\n"
                "block_name = parse_obj_name('the red block', f'objects = {objects}')\n"
                "say(block_name)",
        "scene": {"objects": ["red block", "blue block", "green bowl"], "seed": 2},
    }).json()["id"]
    job = wait_until(lambda: (j := client.get(f"/v1/jobs/{job_id}").json())["status"]
                     in ("succeeded", "failed") and j, timeout_s=300)
    assert job["status"] == "succeeded", job["error"]
    result = job["result"]
    # A wrong answer of the small model is fine; a failure to get one is not.
    assert [c["role"] for c in result["child_calls"]][:1] == ["parse_obj_name"]
    assert result["error"] is None or result["error"]["type"] != "HostCallError", result["error"]
    assert job["progress"]["child_calls"] >= 1
    with engine.connect() as conn:
        roles = conn.execute(select(LlmCall.role).where(LlmCall.tag == f"job:{job_id}")).scalars().all()
    assert "tabletop.parse_obj_name" in roles


def test_bad_scene_or_task_is_a_422_before_any_job(client):
    for body, field in [({"scene": {"objects": ["purple dragon"]}}, "scene"),
                        ({"task": {"template": "no such template"}}, "task"),
                        ({}, "scene")]:
        response = client.post("/v1/execute", json={"kind": "tabletop", "code": "say('hi')", **body})
        assert response.status_code == 422, response.text
        assert response.json()["field"] == field


@pytest.mark.slow  # 140 rendered episodes through two workers: many minutes on 2 cores
def test_hand_written_programs_succeed_on_nine_of_ten_scenes_per_template(client, workers, settings):
    """Issue 5's acceptance: every template's correct program, 10 seeded scenes, over HTTP."""
    if settings.database.url.startswith("postgresql"):
        pytest.skip("the simulator is the subject here; the queue runs it the same on SQLite")
    workers.start(lease_s=15, concurrency=2)
    jobs = {}
    for template in TEMPLATES:
        program = (PROGRAMS / f"{template}.py").read_text()
        for seed in range(SEEDS_PER_TEMPLATE):
            task = task_from_spec({"template": template, "seed": seed, "split": TEMPLATES[template].split})
            response = client.post("/v1/execute", json={
                "kind": "tabletop", "code": fill_program(program, task),
                "task": {"template": template, "seed": seed, "split": TEMPLATES[template].split},
            })
            assert response.status_code == 202, response.text
            jobs[response.json()["id"]] = template

    def finished():
        states = [client.get(f"/v1/jobs/{j}").json() for j in jobs]
        return states if all(s["status"] in ("succeeded", "failed") for s in states) else None

    done = wait_until(finished, timeout_s=1200, interval_s=2)
    assert all(j["status"] == "succeeded" for j in done), [j["error"] for j in done if j["error"]]
    assert all({i["name"] for i in j["images"]} == {"before", "after"} for j in done)
    wins = collections.Counter(jobs[j["id"]] for j in done if j["result"]["success"])
    below = {t: f"{wins[t]}/{SEEDS_PER_TEMPLATE}" for t in TEMPLATES if wins[t] < 9}
    misses = [(jobs[j["id"]], j["result"]["task"]["seed"], j["result"]["error"])
              for j in done if jobs[j["id"]] in below and not j["result"]["success"]]
    assert not below, f"templates below 9/10 over HTTP: {below}; misses: {misses}"
