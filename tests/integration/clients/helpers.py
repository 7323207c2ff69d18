"""What the client tests share: the client package on the path, fresh venvs for the slow tests,
and a server on loopback with API keys on and a worker beside it."""

from __future__ import annotations

import os
import subprocess
import sys
import venv
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
CLIENT_DIR = ROOT / "clients" / "python"
CLIENT_SRC = CLIENT_DIR / "src"
OPENAPI = ROOT / "openapi.yaml"
WORKER_MAIN = "import sys; from app.cli import main; sys.exit(main(sys.argv[1:]))"


def import_client_from_source() -> None:
    """exemplar_client from clients/python/src (its dependencies, httpx and pydantic, are the
    service's too)."""
    if str(CLIENT_SRC) not in sys.path:
        sys.path.insert(0, str(CLIENT_SRC))


def fresh_venv(path: Path, *requirements: str, reuse_env: str | None = None) -> Path:
    """The python of a new venv at `path` with `requirements` pip-installed from the package
    index. With `reuse_env` set in the environment to a venv's directory, that venv is used
    instead and only the local requirements (paths) are reinstalled, without dependencies
    (for working on the tests; CI builds it fresh)."""
    reuse = os.environ.get(reuse_env) if reuse_env else None
    if reuse:
        py = Path(reuse) / "bin" / "python"
        local = [r for r in requirements if r.startswith(("/", "."))]
        if local:
            subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "--force-reinstall",
                            *[r.split("[")[0] for r in local]], check=True, timeout=600)
        return py
    venv.EnvBuilder(with_pip=True).create(path)
    py = path / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check",
                    *requirements], check=True, timeout=1800)
    return py


def admin_key(database_url: str) -> str:
    from app.keys.store import create_key
    from app.store.db import make_engine, make_sessionmaker, session_scope

    engine = make_engine(database_url)
    try:
        with session_scope(make_sessionmaker(engine)) as session:
            key, _ = create_key(session, scope="admin", name="client-tests")
    finally:
        engine.dispose()
    return key


@contextmanager
def worker(database_url: str, log_path: Path, env: dict[str, str] | None = None) -> Iterator[subprocess.Popen]:
    """An `exemplar worker` process on the database until the block ends."""
    full_env = {**os.environ, "EXEMPLAR_DATABASE_URL": database_url, "EXEMPLAR_WORKER_POLL_S": "0.05",
                "EXEMPLAR_WORKER_LEASE_S": "30", "PYTHONPATH": str(ROOT), **(env or {})}
    with open(log_path, "w") as log:
        proc = subprocess.Popen([sys.executable, "-c", WORKER_MAIN, "worker"], cwd=ROOT,
                                env=full_env, stdout=log, stderr=subprocess.STDOUT)
        try:
            yield proc
        finally:
            proc.kill()
            proc.wait(30)
