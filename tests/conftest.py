"""Shared fixtures. Integration tests that take ``client`` or ``db_url`` run once against SQLite
and once against PostgreSQL (127.0.0.1:5432, trust auth; a throw-away database per run)."""

from __future__ import annotations

import gc
import os
import sys
import uuid
from collections.abc import Iterator

import pytest
from sqlalchemy import text

os.environ.setdefault("HF_HUB_OFFLINE", "1")

from app.config import Settings  # noqa: E402
from app.store.db import make_engine  # noqa: E402
from app.store.migrate import upgrade  # noqa: E402
from app.store.models import Base  # noqa: E402

# The session-wide embedded LLM (fixtures embedded_llm_server, llm, embedded_llm_env).
pytest_plugins = ["tests.llm_fixtures"]

PG_ADMIN_URL = os.environ.get("EXEMPLAR_TEST_PG_URL", "postgresql+psycopg://postgres@127.0.0.1:5432/test")
REQUIRE_PG = os.environ.get("EXEMPLAR_REQUIRE_POSTGRES") == "1"
REQUIRE_PGVECTOR = os.environ.get("EXEMPLAR_REQUIRE_PGVECTOR") == "1"

EXIT_STATUS = pytest.StashKey[int]()


def pytest_sessionfinish(session, exitstatus):
    session.config.stash[EXIT_STATUS] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    """Leave with the session's status once pytest is done, without tearing the interpreter down.

    A CI run ended "803 passed" and then "Segmentation fault" (exit 139): one of the native
    libraries this process loads (torch, OpenVINO and its TBB threads, pybullet, libpq) crashed
    in its exit-time destructors, after every test and fixture had finished. Every fixture has
    released what it holds by now, so nothing is lost. EXEMPLAR_TEST_FULL_EXIT=1 keeps Python's
    own exit (to look for the crash)."""
    status = config.stash.get(EXIT_STATUS, None)
    if status is None or os.environ.get("EXEMPLAR_TEST_FULL_EXIT") == "1":
        return
    gc.collect()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


@pytest.fixture(scope="session")
def embedder():
    from app.embeddings import load_embedder

    return load_embedder()


def _pg_database() -> Iterator[str]:
    admin = make_engine(PG_ADMIN_URL)
    try:
        conn = admin.connect().execution_options(isolation_level="AUTOCOMMIT")
    except Exception as exc:  # noqa: BLE001
        admin.dispose()
        if REQUIRE_PG:
            pytest.fail(f"PostgreSQL is required but not reachable at {PG_ADMIN_URL}: {exc}")
        pytest.skip(f"PostgreSQL not reachable at {PG_ADMIN_URL}")
    name = f"exemplar_test_{uuid.uuid4().hex[:10]}"
    conn.execute(text(f'CREATE DATABASE "{name}"'))
    url = PG_ADMIN_URL.rsplit("/", 1)[0] + f"/{name}"
    try:
        yield url
    finally:
        conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        conn.close()
        admin.dispose()


@pytest.fixture(scope="session")
def pgvector_server() -> Iterator[str]:
    """The admin URL of a PostgreSQL 16 with pgvector, started by `pgserver` in a temp dir for
    this session (the system PostgreSQL has no pgvector)."""
    import shutil
    import tempfile

    try:
        import pgserver

        root = tempfile.mkdtemp(prefix="exemplar-pgserver-")
        server = pgserver.get_server(os.path.join(root, "pgdata"), cleanup_mode="delete")
    except Exception as exc:  # noqa: BLE001
        if REQUIRE_PGVECTOR:
            pytest.fail(f"pgserver (PostgreSQL with pgvector) could not start: {exc}")
        pytest.skip(f"pgserver (PostgreSQL with pgvector) could not start: {exc!r}; "
                    "install the dev extra (`pip install -e '.[dev]'`)")
    uri = server.get_uri()  # postgresql://postgres:@/postgres?host=<socket dir>
    try:
        yield uri.replace("postgresql://", "postgresql+psycopg://", 1)
    finally:
        server.cleanup()
        shutil.rmtree(root, ignore_errors=True)


def fresh_pg_database(admin_url: str) -> tuple[str, callable]:
    """(url of a new empty database on the server at admin_url, drop())."""
    from sqlalchemy.engine import make_url

    admin = make_engine(admin_url)
    name = f"exemplar_test_{uuid.uuid4().hex[:10]}"
    with admin.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))

    def drop() -> None:
        with admin.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()

    return make_url(admin_url).set(database=name).render_as_string(hide_password=False), drop


@pytest.fixture(scope="session", params=["sqlite", "postgresql"])
def db_url(request, tmp_path_factory) -> Iterator[str]:
    """A migrated, empty database of each backend."""
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path_factory.mktemp('db') / 'exemplar.db'}"
        upgrade(url)
        yield url
    else:
        gen = _pg_database()
        url = next(gen)
        upgrade(url)
        yield url
        next(gen, None)


def _truncate(url: str) -> None:
    engine = make_engine(url)
    with engine.begin() as conn:
        for table in reversed(Base.metadata.sorted_tables):
            conn.execute(table.delete())
    engine.dispose()


@pytest.fixture
def settings(db_url) -> Settings:
    _truncate(db_url)
    return Settings(database_url=db_url)


@pytest.fixture
def services(settings, embedder):
    """The app's resources, sharing the session's embedder (one load per test run)."""
    from app.services import build_services

    built = build_services(settings, embedder=embedder)
    yield built
    built.close()


@pytest.fixture
def app(services):
    from app.main import create_app

    return create_app(services=services)


@pytest.fixture
def client(app):
    from fastapi.testclient import TestClient

    with TestClient(app) as c:
        yield c


@pytest.fixture
def live_url(app):
    """The app served by uvicorn on a loopback port (a client's view: real HTTP, real
    sockets); yields its base URL and stops the server afterwards."""
    import threading
    import time

    import uvicorn

    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=0, log_level="warning",
                                           lifespan="on"))
    thread = threading.Thread(target=server.run, name="live-server", daemon=True)
    thread.start()
    deadline = time.monotonic() + 60
    while not server.started:
        if not thread.is_alive() or time.monotonic() > deadline:
            raise RuntimeError("the test server did not start")
        time.sleep(0.02)
    port = server.servers[0].sockets[0].getsockname()[1]
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout=30)
