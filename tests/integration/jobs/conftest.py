"""A fresh database per test, on SQLite and on PostgreSQL, and real worker processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from app.jobs.queue import JobQueue
from app.store.db import make_engine
from app.store.migrate import upgrade

ROOT = Path(__file__).resolve().parents[3]
HERE = Path(__file__).resolve().parent
PG_ADMIN_URL = os.environ.get("EXEMPLAR_TEST_PG_ADMIN_URL", "postgresql://postgres@127.0.0.1:5432/test")
WORKER_MAIN = "import sys; from app.cli import main; sys.exit(main(sys.argv[1:]))"


def _pg_admin(sql: str) -> None:
    import psycopg

    with psycopg.connect(PG_ADMIN_URL, autocommit=True) as conn:
        conn.execute(sql)


@pytest.fixture(params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def db_url(request, tmp_path):
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path / 'jobs.db'}"
        upgrade(url)
        yield url
        return
    name = f"exemplar_jobs_{uuid.uuid4().hex[:12]}"
    try:
        _pg_admin(f'CREATE DATABASE "{name}"')
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"PostgreSQL not reachable at {PG_ADMIN_URL}: {exc}")
    base = PG_ADMIN_URL.rsplit("/", 1)[0].replace("postgresql://", "postgresql+psycopg://", 1)
    url = f"{base}/{name}"
    upgrade(url)
    yield url
    _pg_admin(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')


@pytest.fixture
def engine(db_url):
    eng = make_engine(db_url)
    yield eng
    eng.dispose()


@pytest.fixture
def queue(engine) -> JobQueue:
    return JobQueue(engine)


class WorkerProcs:
    """Starts `exemplar worker` processes against the test database; stops them at teardown."""

    def __init__(self, db_url: str, tmp_path: Path):
        self.db_url = db_url
        self.tmp_path = tmp_path
        self.procs: list[subprocess.Popen] = []

    def start(self, *, lease_s: float = 2.0, concurrency: int = 1, grace_s: float = 5.0,
              extra_env: dict[str, str] | None = None) -> subprocess.Popen:
        env = dict(os.environ)
        env.update({
            "EXEMPLAR_DATABASE_URL": self.db_url,
            "EXEMPLAR_WORKER_LEASE_S": str(lease_s),
            "EXEMPLAR_WORKER_POLL_S": "0.05",
            "EXEMPLAR_WORKER_CONCURRENCY": str(concurrency),
            "EXEMPLAR_WORKER_SHUTDOWN_GRACE_S": str(grace_s),
            "EXEMPLAR_WORKER_HANDLER_MODULES": "jobs_fake_handlers",
            "PYTHONPATH": os.pathsep.join([str(ROOT), str(HERE)]),
        })
        env.update(extra_env or {})
        log = open(self.tmp_path / f"worker-{len(self.procs)}.log", "w")
        proc = subprocess.Popen([sys.executable, "-c", WORKER_MAIN, "worker"], cwd=ROOT, env=env,
                                stdout=log, stderr=subprocess.STDOUT)
        self.procs.append(proc)
        return proc

    def stop_all(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGKILL)
                proc.wait(10)


@pytest.fixture
def workers(db_url, tmp_path):
    procs = WorkerProcs(db_url, tmp_path)
    yield procs
    procs.stop_all()


def wait_until(predicate, timeout_s: float = 30.0, interval_s: float = 0.05):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(interval_s)
    raise AssertionError(f"condition not met within {timeout_s} s")
