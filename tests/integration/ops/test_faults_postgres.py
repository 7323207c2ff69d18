"""PostgreSQL restarted under load: a private cluster (never the shared one) behind a real
`exemplar serve`; during the outage every answer is a 503 with a message (never a 500 or a
dropped connection), and afterwards the same service process answers again."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

import httpx
import pytest

from app.store.migrate import upgrade
from tests.integration.api.serving import free_port, serve

# a private PostgreSQL cluster: initdb, restarts
pytestmark = [pytest.mark.postgres, pytest.mark.slow]

PG_BIN = Path("/usr/lib/postgresql/15/bin")


class PrivateCluster:
    """initdb + pg_ctl in a temporary directory, on a free loopback port."""

    def __init__(self) -> None:
        self.dir = Path(tempfile.mkdtemp(prefix="exemplar-pg-", dir="/tmp"))
        self.data = self.dir / "data"
        self.port = free_port("127.0.0.1")
        self.url = f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/postgres"
        self._as_postgres = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
        if self._as_postgres:
            shutil.chown(self.dir, "postgres", "postgres")
        os.chmod(self.dir, 0o755)
        self._run(PG_BIN / "initdb", "-D", self.data, "-A", "trust", "-U", "postgres", "-E", "UTF8")

    def _run(self, *argv) -> None:
        subprocess.run([*self._as_postgres, *map(str, argv)], check=True, capture_output=True,
                       timeout=120)

    def start(self) -> None:
        self._run(PG_BIN / "pg_ctl", "-D", self.data, "-l", self.dir / "pg.log", "-w", "-o",
                  f"-p {self.port} -k {self.dir} -c listen_addresses=127.0.0.1", "start")

    def stop(self) -> None:
        self._run(PG_BIN / "pg_ctl", "-D", self.data, "-m", "fast", "-w", "stop")

    def remove(self) -> None:
        try:
            self.stop()
        except subprocess.CalledProcessError:
            pass
        shutil.rmtree(self.dir, ignore_errors=True)


@pytest.fixture
def cluster():
    if not (PG_BIN / "initdb").exists():
        pytest.skip(f"no PostgreSQL binaries in {PG_BIN}")
    pg = PrivateCluster()
    pg.start()
    yield pg
    pg.remove()


def test_postgres_restart_gives_503s_then_recovers(cluster, tmp_path):
    upgrade(cluster.url)
    with serve(cluster.url, host="127.0.0.1", operator=True, log_path=tmp_path / "serve.log") as served:
        base = served.base_url
        http = httpx.Client(base_url=base, timeout=30)
        assert http.post("/v1/pools", json={"name": "before", "domain": "math"}).status_code == 201
        statuses: Counter = Counter()
        bodies: list[dict] = []
        stop = threading.Event()

        def load() -> None:
            with httpx.Client(base_url=base, timeout=30) as c:
                while not stop.is_set():
                    try:
                        r = c.get("/v1/pools")
                    except httpx.TransportError as exc:  # a dropped connection
                        statuses[type(exc).__name__] += 1
                        continue
                    statuses[r.status_code] += 1
                    if r.status_code != 200:
                        bodies.append(r.json())

        threads = [threading.Thread(target=load) for _ in range(4)]
        for t in threads:
            t.start()
        time.sleep(1.0)
        cluster.stop()
        try:
            r = http.get("/v1/pools")
            assert r.status_code == 503
            assert "database is unavailable" in r.json()["detail"]
            assert r.headers["retry-after"]
            r = http.post("/v1/pools", json={"name": "during", "domain": "math"})
            assert r.status_code == 503
            assert http.get("/readyz").status_code == 503
            assert "exemplar_database_up 0.0" in http.get("/metrics").text
            time.sleep(1.0)
        finally:
            cluster.start()
        deadline = time.monotonic() + 30
        while http.get("/v1/pools").status_code != 200:
            assert time.monotonic() < deadline, "the service did not recover"
            time.sleep(0.2)
        time.sleep(0.5)
        stop.set()
        for t in threads:
            t.join(30)
        assert set(statuses) <= {200, 503}, statuses  # no 500, no dropped connection
        assert statuses[200] > 0 and statuses[503] > 0, statuses
        assert all("database" in b["detail"] for b in bodies)
        assert http.post("/v1/pools", json={"name": "after", "domain": "math"}).status_code == 201
        names = {p["name"] for p in http.get("/v1/pools").json()["items"]}
        assert {"before", "after"} <= names and "during" not in names
        http.close()
