"""Serve the app in a subprocess on a free port (uvicorn, as `uvicorn --factory` does, or
`exemplar serve` as an operator starts it), the way a client reaches it. No LLM is started: the LLM endpoint is a closed loopback port, so features
that use one degrade (their errors are reported in the answer) instead of starting the model."""

from __future__ import annotations

import ipaddress
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx
import psutil

ROOT = Path(__file__).resolve().parents[3]


def free_port(host: str = "127.0.0.1") -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def closed_port() -> int:
    """A loopback port nothing listens on (bound and released: connections are refused)."""
    return free_port()


@dataclass
class Server:
    base_url: str
    pid: int
    log_path: Path

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")


def own_non_loopback_ipv4() -> str | None:
    """An IPv4 address of this machine that is not loopback (None when it has none)."""
    for addrs in psutil.net_if_addrs().values():
        for addr in addrs:
            if addr.family == socket.AF_INET and not ipaddress.ip_address(addr.address).is_loopback:
                return addr.address
    return None


@contextmanager
def serve(database_url: str, *, env: dict[str, str] | None = None, host: str = "127.0.0.1",
          operator: bool = False, log_path: Path | None = None,
          startup_timeout_s: float = 240.0) -> Iterator[Server]:
    """The app on a free port of ``host`` until the block ends, its output in ``Server.log()``.

    By default uvicorn serves `create_app` with this process's environment (warnings and errors
    only). ``operator=True`` runs `exemplar serve` as `make run` does (its uvicorn options, its
    logging) with no EXEMPLAR_* variable but those given.
    """
    port = free_port(host)
    inherited = {k: v for k, v in os.environ.items()
                 if not (operator and k.startswith("EXEMPLAR_"))}
    full_env = {
        **inherited,
        "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
        "HF_HUB_OFFLINE": "1",
        "EXEMPLAR_DATABASE_URL": database_url,
        "EXEMPLAR_LLM_BASE_URL": f"http://127.0.0.1:{closed_port()}/v1",
        "EXEMPLAR_LLM_START": "lazy",
        "EXEMPLAR_LLM_RETRIES": "0",
        **(env or {}),
    }
    if operator:
        command = ["-m", "app.cli", "serve", "--host", host, "--port", str(port)]
    else:
        command = ["-m", "uvicorn", "--factory", "app.main:create_app", "--host", host,
                   "--port", str(port), "--log-level", "warning"]
    if log_path is None:
        fd, name = tempfile.mkstemp(prefix="exemplar-server-", suffix=".log")
        os.close(fd)
        path, temporary = Path(name), True
    else:
        path, temporary = log_path, False
    log_file = open(path, "w")
    proc = subprocess.Popen([sys.executable, *command], cwd=ROOT, env=full_env, stdout=log_file,
                            stderr=subprocess.STDOUT, start_new_session=True)
    server = Server(f"http://{host}:{port}", proc.pid, path)
    try:
        deadline = time.monotonic() + startup_timeout_s
        while True:
            if proc.poll() is not None:
                raise RuntimeError(f"the server exited with {proc.returncode}:\n"
                                   f"{server.log()[-4000:]}")
            try:
                if httpx.get(f"{server.base_url}/healthz", timeout=2.0).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError(f"the server did not answer /healthz in {startup_timeout_s:g} s:"
                                   f"\n{server.log()[-4000:]}")
            time.sleep(0.2)
        yield server
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
        log_file.close()
        if temporary:
            os.unlink(path)
