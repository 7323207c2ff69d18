"""Resident memory of `make run`'s process tree (scripts/run-local.sh: one embedded LLM server
shared by the API and the worker) against the layout where each process starts its own
embedded model (the API, and the worker on its first LLM job), measured in the same run.

For each layout: the tree's RSS once the API is ready (idle), then after one tabletop job that
calls a child LMP and one augment job, and the number of llama.cpp servers in the tree.

    .venv/bin/python bench/run_memory.py
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import psutil

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
sys.path.insert(0, str(ROOT))

from app.llm.embedded import free_loopback_port  # noqa: E402

SEED = {"question": "Sam has 5 apples and buys 3 more. How many apples does he have?",
        "answer": "apples = 5\nbought = 3\nans = apples + bought"}
ROBOT = ("objects = ['red block', 'blue bowl']\n"
         "block_name = parse_obj_name('the red block', f'objects = {objects}')\n"
         "put_first_on_second(block_name, 'blue bowl')")


def tree(root: psutil.Process) -> list[psutil.Process]:
    return [root, *root.children(recursive=True)]


def rss_mb(root: psutil.Process) -> float:
    total = 0
    for p in tree(root):
        try:
            total += p.memory_info().rss
        except psutil.Error:
            pass
    return total / 2**20


def llama_servers(root: psutil.Process) -> int:
    n = 0
    for p in tree(root):
        try:
            n += "app.llm.serve_embedded" in p.cmdline()
        except psutil.Error:
            pass
    return n


def wait_job(http: httpx.Client, job_id: str) -> str:
    for _ in range(120):
        job = http.get(f"/v1/jobs/{job_id}", params={"wait_s": 10}).json()
        if job["status"] in ("succeeded", "failed", "cancelled"):
            return job["status"]
    return "timeout"


def measure(shared: bool) -> dict:
    tmp = Path(tempfile.mkdtemp(prefix="exemplar-mem-"))
    port = free_loopback_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("EXEMPLAR_LLM")}
    env.update({"EXEMPLAR_DATABASE_URL": f"sqlite:///{tmp / 'exemplar.db'}",
                "EXEMPLAR_PORT": str(port), "EXEMPLAR_LLM_EMBEDDED_PORT": str(free_loopback_port()),
                "BIN": str(BIN), "PYTHONPATH": str(ROOT)})
    subprocess.run([str(BIN / "exemplar"), "migrate"], env=env, check=True, capture_output=True)
    if shared:
        cmd = [str(ROOT / "scripts" / "run-local.sh")]
    else:  # what make run did before: each process starts its own embedded model
        cmd = ["bash", "-c", f'"{BIN}/exemplar" worker & trap "kill $!" EXIT; "{BIN}/exemplar" serve']
    log = open(tmp / "run.log", "w")
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)
    root = psutil.Process(proc.pid)
    http = httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=60)
    try:
        for _ in range(480):
            try:
                if http.get("/readyz").status_code == 200:
                    break
            except httpx.TransportError:
                pass
            time.sleep(0.5)
        time.sleep(5)
        idle = rss_mb(root)
        http.post("/v1/pools", json={"name": "m", "domain": "math"})
        http.post("/v1/pools/m/examples", json={"examples": [SEED]})
        jobs = [http.post("/v1/augment", json={"pool": "m", "stages": [1], "retries": 0}).json()["id"],
                http.post("/v1/execute", json={"kind": "tabletop", "code": ROBOT, "scene": {
                    "objects": ["red block", "blue bowl"]}}).json()["id"]]
        statuses = [wait_job(http, j) for j in jobs]
        time.sleep(3)
        return {"idle_mb": idle, "after_jobs_mb": rss_mb(root), "llama_servers": llama_servers(root),
                "jobs": statuses}
    finally:
        http.close()
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(60)
        log.close()


def main() -> None:
    own = measure(shared=False)
    shared = measure(shared=True)
    for name, m in (("a model per process", own), ("one shared server (make run)", shared)):
        print(f"{name:30s} idle {m['idle_mb']:7.0f} MB   after a tabletop + an augment job "
              f"{m['after_jobs_mb']:7.0f} MB   llama.cpp servers {m['llama_servers']}   jobs {m['jobs']}")
    print(f"shared / per-process: idle {shared['idle_mb'] / own['idle_mb']:.2f}x, after jobs "
          f"{shared['after_jobs_mb'] / own['after_jobs_mb']:.2f}x")


if __name__ == "__main__":
    main()
