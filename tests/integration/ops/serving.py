"""`exemplar serve` as a subprocess on a chosen address (for the ops tests)."""

from __future__ import annotations

import ipaddress
import os
import signal
import socket
import subprocess
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import httpx
import psutil

ROOT = Path(__file__).resolve().parents[3]


def own_non_loopback_ipv4() -> str | None:
    """An IPv4 address of this machine that is not loopback (None when it has none)."""
    for addrs in psutil.net_if_addrs().values():
        for addr in addrs:
            if addr.family == socket.AF_INET and not ipaddress.ip_address(addr.address).is_loopback:
                return addr.address
    return None


def free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


@contextmanager
def serve(db_url: str, host: str, log_path: Path, **env_extra: str):
    """Run `exemplar serve --host HOST` on a free port; yields (base_url, log_path)."""
    port = free_port(host)
    env = {k: v for k, v in os.environ.items() if not k.startswith("EXEMPLAR_")}
    env.update({"EXEMPLAR_DATABASE_URL": db_url, "EXEMPLAR_LLM_START": "lazy",
                "EXEMPLAR_LLM_BASE_URL": "http://127.0.0.1:9/v1", "HF_HUB_OFFLINE": "1",
                "PYTHONPATH": str(ROOT), **env_extra})
    log = open(log_path, "w")
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--host", host,
                             "--port", str(port)], cwd=ROOT, env=env, stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    base = f"http://{host}:{port}"
    try:
        deadline = time.monotonic() + 120
        while True:
            assert proc.poll() is None, log_path.read_text()[-3000:]
            try:
                if httpx.get(f"{base}/healthz", timeout=2).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert time.monotonic() < deadline, log_path.read_text()[-3000:]
            time.sleep(0.3)
        yield base
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
        log.close()
