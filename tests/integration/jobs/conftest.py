"""Job fixtures: a queue on each backend (see tests/conftest.py) and real worker processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from app.jobs.queue import JobQueue
from app.store.db import make_engine

ROOT = Path(__file__).resolve().parents[3]
HERE = Path(__file__).resolve().parent
WORKER_MAIN = "import sys; from app.cli import main; sys.exit(main(sys.argv[1:]))"


@pytest.fixture
def engine(settings):
    """An engine on the emptied database of tests/conftest.py's `settings` (both backends)."""
    eng = make_engine(settings.database.url)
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
            "EXEMPLAR_JOB_RETRY_BACKOFF_S": "0",  # tests of back-off set their own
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
def workers(settings, tmp_path):
    procs = WorkerProcs(settings.database.url, tmp_path)
    yield procs
    procs.stop_all()
