"""Serve the app on a loopback port in a subprocess (uvicorn, as `uvicorn --factory` does), the way
a client reaches it. No LLM is started: the LLM endpoint is a closed loopback port, so features
that use one degrade (their errors are reported in the answer) instead of starting the model."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[3]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def closed_port() -> int:
    """A loopback port nothing listens on (bound and released: connections are refused)."""
    return free_port()


class Server:
    def __init__(self, base_url: str, log_path: Path) -> None:
        self.base_url = base_url
        self.log_path = log_path

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")


@contextmanager
def serve(database_url: str, *, env: dict[str, str] | None = None,
          startup_timeout_s: float = 240.0) -> Iterator[Server]:
    """The app served by uvicorn on a free loopback port until the block ends; its output
    (warnings and errors only) goes to ``Server.log()``."""
    port = free_port()
    log_file = tempfile.NamedTemporaryFile(prefix="exemplar-server-", suffix=".log", delete=False)
    full_env = {
        **os.environ,
        "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
        "HF_HUB_OFFLINE": "1",
        "EXEMPLAR_DATABASE_URL": database_url,
        "EXEMPLAR_LLM_BASE_URL": f"http://127.0.0.1:{closed_port()}/v1",
        "EXEMPLAR_LLM_START": "lazy",
        "EXEMPLAR_LLM_RETRIES": "0",
        **(env or {}),
    }
    proc = subprocess.Popen(
        [sys.executable, "-m", "uvicorn", "--factory", "app.main:create_app", "--host",
         "127.0.0.1", "--port", str(port), "--log-level", "warning"],
        cwd=ROOT, env=full_env, stdout=log_file, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    server = Server(base, Path(log_file.name))
    try:
        deadline = time.monotonic() + startup_timeout_s
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"the server exited with {proc.returncode}:\n"
                                   f"{server.log()[-4000:]}")
            try:
                if httpx.get(f"{base}/healthz", timeout=1.0).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError(f"the server did not answer /healthz in {startup_timeout_s:g} s:"
                                   f"\n{server.log()[-4000:]}")
            time.sleep(0.2)
        yield server
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log_file.close()
        os.unlink(log_file.name)
