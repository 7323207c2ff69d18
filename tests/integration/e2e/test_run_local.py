"""`make run` as a user runs it: scripts/run-local.sh starts one embedded LLM server, two
workers and the API; an augment job and a robot program with a child LMP both finish through the real
worker, and the host holds exactly one llama.cpp server (issue 13). Both databases."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import psutil
import pytest

from app.llm.embedded import free_loopback_port

ROOT = Path(__file__).resolve().parents[3]
SEED = {"question": "Sam has 5 apples and buys 3 more. How many apples does he have?",
        "answer": "apples = 5\nbought = 3\nans = apples + bought"}
ROBOT = ("objects = ['red block', 'blue bowl']\n"
         "block_name = parse_obj_name('the red block', f'objects = {objects}')\n"
         "put_first_on_second(block_name, 'blue bowl')")

# the whole stack with the real embedded LLM, per backend
pytestmark = [pytest.mark.e2e, pytest.mark.llm, pytest.mark.slow]


def _llama_servers(root: psutil.Process) -> list[list[str]]:
    """The command lines of the llama.cpp servers under `root`."""
    found = []
    for proc in root.children(recursive=True):
        try:
            cmdline = proc.cmdline()
        except psutil.Error:  # exited (or a zombie) since it was listed
            continue
        if "app.llm.serve_embedded" in cmdline or "llama_cpp.server" in cmdline:
            found.append(cmdline)
    return found


def _wait_job(http: httpx.Client, job_id: str, timeout_s: float) -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = http.get(f"/v1/jobs/{job_id}", params={"wait_s": 10}).json()
        if job["status"] in ("succeeded", "failed", "cancelled"):
            return job
    raise AssertionError(f"job {job_id} still {job['status']} after {timeout_s} s")


@pytest.fixture
def run_local(db_url, settings, tmp_path):
    """The script with the test database, on free ports; stopped (and checked stopped) after."""
    port, llm_port = free_loopback_port(), free_loopback_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("EXEMPLAR_LLM")}
    env.update({"EXEMPLAR_DATABASE_URL": db_url, "EXEMPLAR_PORT": str(port),
                "EXEMPLAR_LLM_EMBEDDED_PORT": str(llm_port), "EXEMPLAR_WORKER_POLL_S": "0.1",
                "EXEMPLAR_LLM_START": "eager", "BIN": str(Path(sys.executable).parent),
                "PYTHONPATH": str(ROOT)})
    log = open(tmp_path / "run-local.log", "w")
    proc = subprocess.Popen([str(ROOT / "scripts" / "run-local.sh")], cwd=ROOT, env=env,
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    http = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=60)
    try:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline:
            assert proc.poll() is None, (tmp_path / "run-local.log").read_text()[-3000:]
            try:
                if http.get("/readyz").status_code == 200:
                    break
            except httpx.TransportError:
                pass
            time.sleep(0.5)
        else:
            raise AssertionError((tmp_path / "run-local.log").read_text()[-3000:])
        yield proc, http, llm_port
    finally:
        http.close()
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
        log.close()


def test_one_llm_server_serves_the_api_and_the_worker(run_local, tmp_path):
    proc, http, llm_port = run_local
    assert http.post("/v1/pools", json={"name": "m", "domain": "math"}).status_code == 201
    assert http.post("/v1/pools/m/examples", json={"examples": [SEED]}).status_code == 201
    augment = http.post("/v1/augment", json={"pool": "m", "stages": [1], "retries": 0})
    assert augment.status_code == 202, augment.text
    robot = http.post("/v1/execute", json={"kind": "tabletop", "code": ROBOT,
                                           "scene": {"objects": ["red block", "blue bowl"]}})
    assert robot.status_code == 202, robot.text

    robot_job = _wait_job(http, robot.json()["id"], 300)
    assert robot_job["status"] == "succeeded", robot_job
    assert robot_job["progress"]["child_calls"] >= 1
    augment_job = _wait_job(http, augment.json()["id"], 600)
    # The job finishing is the point (it hung in a real worker before): accepted or rejected,
    # stage 1 made its LLM calls through the shared server.
    assert augment_job["status"] == "succeeded", augment_job
    assert augment_job["result"]["counts"]["llm_calls"] >= 1

    servers = _llama_servers(psutil.Process(proc.pid))
    assert len(servers) == 1, servers
    ready = http.get("/readyz").json()
    endpoint = f"http://127.0.0.1:{llm_port}/v1"
    assert ready["checks"]["llm"]["endpoint"] == endpoint
    # make run starts two workers (EXEMPLAR_RUN_WORKERS), both on the one server.
    assert [w["llm_endpoint"] for w in ready["workers"]] == [endpoint, endpoint]
