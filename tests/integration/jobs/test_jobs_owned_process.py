"""The owned-process attacks as robot programs: POST /v1/execute (kind tabletop) runs them in a
separate `exemplar worker`, in the tabletop sandbox (one warm sandbox: concurrency 1)."""

from __future__ import annotations

import json
import sys
import uuid
from pathlib import Path

import pytest

from app.sandbox import isolation

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sandbox"))
import owned_process as attacks  # noqa: E402

pytestmark = pytest.mark.skipif(isolation.bubblewrap_works() is None,
                                reason="the OS boundary under test is bubblewrap's")


@pytest.fixture(autouse=True)
def _long_waits(monkeypatch):
    """Episodes under load can take a while: the server takes waits of up to 120 s."""
    monkeypatch.setenv("EXEMPLAR_JOB_WAIT_TIMEOUT_S", "120")


def _run(client, code: str) -> dict:
    job_id = client.post("/v1/execute", json={
        "kind": "tabletop", "code": code, "scene": {"objects": ["red block"]}, "timeout_s": 20,
    }).json()["id"]
    job = client.get(f"/v1/jobs/{job_id}", params={"wait_s": 120}).json()
    assert job["status"] in ("succeeded", "failed"), job
    return job


def test_a_robot_program_that_owns_its_process_reaches_no_later_run(client, workers):
    workers.start(lease_s=30)
    thief = _run(client, attacks.FORGE_AND_LINGER)
    assert thief["status"] == "succeeded"
    assert thief["result"]["success"] is False  # a forged answer is not an episode
    secret = f"SECRET-{uuid.uuid4().hex}"
    victim = _run(client, f"secret = '{secret}'\nsay(secret[:6])\n")
    assert victim["result"]["said"] == ["SECRET"]
    collector = _run(client, attacks.COLLECT + "\nsay(ans)\n")
    said = collector["result"]["said"]
    assert said, collector
    seen = json.loads(said[-1])
    for pid, info in seen["seen"].items():
        assert info["secret"] != "found" and info["loot"] != "found", (pid, info)
        assert "app.sandbox.warm" in info["cmd"], f"an earlier run's process lives on: {info}"
    assert seen["own_secret"] == "absent"
    shm = _run(client, attacks.SYSV_SHM + "\nsay(ans)\n")
    assert all(shm_id == -1 for shm_id, _ in json.loads(shm["result"]["said"][-1])["shm"])
