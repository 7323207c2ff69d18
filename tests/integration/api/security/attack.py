"""Shared pieces of the web-surface attack corpus (tests/integration/api/security)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import httpx

from app.keys import create_key
from app.store.db import make_engine, make_sessionmaker


def new_key(db_url: str, scope: str = "admin", name: str = "attacker") -> str:
    """A key written straight into the database, as `exemplar keys create` does."""
    engine = make_engine(db_url)
    try:
        with make_sessionmaker(engine)() as session:
            return create_key(session, scope=scope, name=name)[0]
    finally:
        engine.dispose()


def bearer(key: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {key}"}


def error(response: httpx.Response, status: int) -> str:
    """The ErrorOut detail of an answer that must have `status` (never a 500)."""
    assert response.status_code == status, (response.status_code, response.text[:500])
    body = response.json()
    assert set(body) >= {"detail", "field"} and isinstance(body["detail"], str), body
    return body["detail"]


def strict_json(line: str):
    """json.loads that refuses NaN/Infinity, as any other JSON parser does."""
    def refuse(name: str):
        raise ValueError(f"{name} is not JSON")
    return json.loads(line, parse_constant=refuse)


def raw_json(client: httpx.Client, method: str, path: str, body: bytes, **kw) -> httpx.Response:
    """Send `body` as is (json= would refuse to encode NaN or a lone surrogate)."""
    return client.request(method, path, content=body,
                          headers={"content-type": "application/json", **kw.pop("headers", {})},
                          **kw)


ROOT = Path(__file__).resolve().parents[4]


@dataclass
class Served:
    base_url: str
    pid: int
    log_path: Path

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextmanager
def exemplar_serve(db_url: str, **env_extra: str) -> Iterator[Served]:
    """`exemplar serve` on a free loopback port, as `make run` starts the API (the operator's
    way: its uvicorn options, its logging); the EXEMPLAR_* environment is only what is given."""
    port = free_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("EXEMPLAR_")}
    env.update({"EXEMPLAR_DATABASE_URL": db_url, "EXEMPLAR_LLM_START": "lazy",
                "EXEMPLAR_LLM_BASE_URL": f"http://127.0.0.1:{free_port()}/v1",
                "EXEMPLAR_LLM_RETRIES": "0", "HF_HUB_OFFLINE": "1",
                "PYTHONPATH": str(ROOT), **env_extra})
    log_file = tempfile.NamedTemporaryFile(prefix="exemplar-serve-", suffix=".log", delete=False)
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", "serve", "--host", "127.0.0.1",
                             "--port", str(port)], cwd=ROOT, env=env, stdout=log_file,
                            stderr=subprocess.STDOUT, start_new_session=True)
    served = Served(f"http://127.0.0.1:{port}", proc.pid, Path(log_file.name))
    try:
        deadline = time.monotonic() + 240
        while True:
            assert proc.poll() is None, served.log()[-3000:]
            try:
                if httpx.get(f"{served.base_url}/healthz", timeout=2).status_code == 200:
                    break
            except httpx.TransportError:
                pass
            assert time.monotonic() < deadline, served.log()[-3000:]
            time.sleep(0.2)
        yield served
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
        log_file.close()
        os.unlink(log_file.name)
