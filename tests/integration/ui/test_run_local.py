"""`make run`'s script (scripts/run-local.sh) as a user runs it: it starts the API and two
workers (and, in the `llm` variant, the embedded LLM server), every process logs in one format,
and Ctrl-C (SIGINT to the whole foreground process group, as a terminal sends it) stops them all
with exit status 0."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from app.store.migrate import upgrade
from tests.integration.api.serving import ROOT, free_port

SCRIPT = ROOT / "scripts" / "run-local.sh"


def _run_and_interrupt(tmp_path: Path, env: dict[str, str], startup_s: float) -> tuple[int, list[str]]:
    db = f"sqlite:///{tmp_path / 'exemplar.db'}"
    upgrade(db)
    port = free_port()
    log_path = tmp_path / "run.log"
    inherited = {k: v for k, v in os.environ.items() if k != "EXEMPLAR_LLM_BASE_URL"}
    full_env = {**inherited, "BIN": str(Path(sys.executable).parent), "EXEMPLAR_DATABASE_URL": db,
                "EXEMPLAR_PORT": str(port), "EXEMPLAR_HOST": "127.0.0.1", "HF_HUB_OFFLINE": "1",
                "EXEMPLAR_WORKER_POLL_S": "0.2", "EXEMPLAR_LOG_FORMAT": "json",
                "EXEMPLAR_LOG_LEVEL": "INFO",
                "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""), **env}
    with open(log_path, "w") as log:
        proc = subprocess.Popen(["bash", str(SCRIPT)], cwd=ROOT, env=full_env, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + startup_s
        while True:
            assert proc.poll() is None, f"run-local.sh exited {proc.returncode}:\n{log_path.read_text()[-4000:]}"
            try:
                ready = httpx.get(f"{base}/readyz", timeout=5)
                if ready.status_code == 200 and len(ready.json().get("workers", [])) >= 2:
                    break
            except (httpx.HTTPError, ValueError):
                pass
            assert time.monotonic() < deadline, f"not ready in {startup_s} s:\n{log_path.read_text()[-4000:]}"
            time.sleep(0.5)
        for _ in range(3):  # what a health checker does: none of it may log at INFO
            httpx.get(f"{base}/readyz", timeout=30)
        os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C
        status = proc.wait(timeout=90)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return status, [line for line in log_path.read_text().splitlines() if line.strip()]


def _assert_one_format(lines: list[str]) -> list[dict]:
    records = []
    for line in lines:
        try:
            record = json.loads(line)
        except ValueError:
            raise AssertionError(f"a line not in the JSON log format: {line!r}") from None
        assert {"ts", "level", "logger", "message"} <= set(record), record
        records.append(record)
    assert not [r for r in records if r["logger"].startswith(("httpx", "httpcore", "uvicorn.access"))]
    return records


@pytest.mark.e2e
def test_run_local_with_the_scripted_llm_stops_cleanly_on_ctrl_c(tmp_path, fake_llm_server):
    status, lines = _run_and_interrupt(tmp_path, {
        "EXEMPLAR_LLM_BASE_URL": fake_llm_server.base_url, "EXEMPLAR_LLM_MODEL": "fake"}, 300)
    records = _assert_one_format(lines)
    assert status == 0, "\n".join(lines[-30:])
    messages = " ".join(r["message"] for r in records)
    assert "exemplar listening on" in messages and "stopping" in messages
    assert not [r for r in records if r["level"] in ("ERROR", "CRITICAL")], records


@pytest.mark.e2e
@pytest.mark.llm
def test_run_local_with_the_embedded_llm_logs_in_one_format(tmp_path):
    status, lines = _run_and_interrupt(tmp_path, {"EXEMPLAR_LLM_EMBEDDED_PORT": str(free_port())}, 600)
    records = _assert_one_format(lines)
    assert status == 0, "\n".join(lines[-30:])
    assert any(r["message"].startswith("embedded LLM") for r in records)
