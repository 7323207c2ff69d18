"""A served app and a real `exemplar worker` on a test database, for the console's tests."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

from tests.integration.api.serving import ROOT, closed_port

WORKER_MAIN = "import sys; from app.cli import main; sys.exit(main(sys.argv[1:]))"


def offline_env(database_url: str) -> dict[str, str]:
    """What every process of a test gets: the database, no LLM (a closed loopback port)."""
    return {"EXEMPLAR_DATABASE_URL": database_url, "HF_HUB_OFFLINE": "1",
            "EXEMPLAR_LLM_BASE_URL": f"http://127.0.0.1:{closed_port()}/v1",
            "EXEMPLAR_LLM_START": "lazy", "EXEMPLAR_LLM_RETRIES": "0"}


class Worker:
    """`exemplar worker` against the test database until `stop()`."""

    def __init__(self, database_url: str, log_path: Path, env: dict[str, str] | None = None):
        env = {**os.environ, **offline_env(database_url), "EXEMPLAR_WORKER_POLL_S": "0.1",
               "EXEMPLAR_WORKER_LEASE_S": "20",
               "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""),
               **(env or {})}
        self.log_path = log_path
        self._log = open(log_path, "w")
        self.proc = subprocess.Popen([sys.executable, "-c", WORKER_MAIN, "worker"], cwd=ROOT,
                                     env=env, stdout=self._log, stderr=subprocess.STDOUT)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()


CSRF_TOKEN = re.compile(r'name="csrf_token" value="([^"]+)"')


def csrf_token(client, page: str = "/ui/pools") -> str:
    """The CSRF token of the forms on `page` as `client` (httpx, or a TestClient: it keeps the
    cookie the token is bound to) sees it."""
    response = client.get(page)
    match = CSRF_TOKEN.search(response.text)
    assert match, f"no csrf_token on {page} ({response.status_code})"
    return match.group(1)
