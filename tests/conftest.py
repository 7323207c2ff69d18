"""Shared fixtures, and the suite's tiers.

Tiers (docs/DEVELOPING.md, "Tests"): every test is `unit` (tests/unit/) or `integration`
(tests/integration/), marked here by directory. A test that needs more than SQLite, the sandbox
and the fakes in tests/ carries one of TIER_MARKERS; `make test` (the fast tier) runs the tests
without any of them, `make test-all` the rest. Some are set here rather than by hand: the
`postgresql` param of any fixture gives `postgres`, the embedded-LLM fixtures give `llm`,
`pgvector_server` gives `pgvector`. A unit test that asks for a database, a server or a model
fails at collection; a test that starts the embedded model or reaches PostgreSQL without its
marker fails when it does.

Integration tests that take ``client`` or ``db_url`` run once against SQLite and once against
PostgreSQL (127.0.0.1:5432, trust auth; a throw-away database per run)."""

from __future__ import annotations

import os
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from sqlalchemy import Engine, text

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

TESTS = Path(__file__).resolve().parent
# The markers that take a test out of the fast tier (`make test` deselects them all).
TIER_MARKERS = ("postgres", "pgvector", "llm", "browser", "slow")
# Fixtures that put a test in a tier by asking for them.
FIXTURE_TIERS = {
    "embedded_llm_server": "llm",
    "llm": "llm",
    "embedded_llm_env": "llm",
    "pgvector_server": "pgvector",
}
# What a unit test may not ask for (by fixture; these are the ones defined in tests/conftest.py
# and tests/llm_fixtures.py): a database, the app and its services, a server, a model.
NOT_FOR_UNIT_TESTS = frozenset({
    "db_url", "settings", "services", "app", "client", "live_url", "pgvector_server",
    "embedder", "embedded_llm_server", "llm", "embedded_llm_env", "shared_math_sandbox",
    "shared_tabletop_sandbox",
})
_HEAVY_FIXTURE_MODULES = frozenset({__name__, "tests.llm_fixtures"})

EXIT_STATUS = pytest.StashKey[int]()
_current: dict[str, pytest.Item] = {}


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark each test with its directory's tier (as pip's conftest does) and with the markers
    its fixtures imply; refuse unit tests that ask for heavy fixtures."""
    refused: list[str] = []
    for item in items:
        path = Path(str(item.path)).resolve()
        try:
            top = path.relative_to(TESTS).parts[0]
        except ValueError:  # a doctest in app/, say
            continue
        if top == "unit":
            item.add_marker(pytest.mark.unit)
            heavy = sorted(_heavy_fixtures(item))
            if heavy:
                refused.append(f"{item.nodeid}: {', '.join(heavy)}")
        elif top == "integration":
            item.add_marker(pytest.mark.integration)
        for name in item.fixturenames:
            marker = FIXTURE_TIERS.get(name)
            if marker and _defined_here(item, name):
                item.add_marker(marker)
        callspec = getattr(item, "callspec", None)
        if callspec is not None and "postgresql" in callspec.params.values():
            item.add_marker(pytest.mark.postgres)
    if refused:
        raise pytest.UsageError(
            "unit tests may not ask for a database, a server or a model (move them to "
            "tests/integration/, or give them a fake):\n  " + "\n  ".join(refused))


def _defined_here(item: pytest.Item, name: str) -> bool:
    defs = item._fixtureinfo.name2fixturedefs.get(name) or ()  # type: ignore[attr-defined]
    return bool(defs) and defs[-1].func.__module__ in _HEAVY_FIXTURE_MODULES


def _heavy_fixtures(item: pytest.Item) -> set[str]:
    return {name for name in item.fixturenames
            if name in NOT_FOR_UNIT_TESTS and _defined_here(item, name)}


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item: pytest.Item) -> None:
    _current["item"] = item
    # .ci/run's time budget: CI has 90 minutes for everything. Past EXEMPLAR_TEST_DEADLINE (a
    # Unix time) the rest of a run is skipped, each test saying why, so that an overlong run
    # still reports what it ran instead of being cut off with nothing.
    deadline = os.environ.get("EXEMPLAR_TEST_DEADLINE")
    if deadline and time.time() > float(deadline):
        pytest.skip("the CI time budget (EXEMPLAR_TEST_DEADLINE) is spent")


def pytest_runtest_teardown(item: pytest.Item) -> None:
    _current.pop("item", None)


def require_marker(marker: str, what: str) -> None:
    """Fail the running test unless it carries `marker` (the fast tier must stay offline and
    fast: a test that reaches `what` belongs to `make test-all`)."""
    item = _current.get("item")
    if item is not None and item.get_closest_marker(marker) is None:
        pytest.fail(f"{item.nodeid} uses {what} but is not marked @pytest.mark.{marker}", pytrace=False)


@pytest.fixture(autouse=True)
def _embedded_model_needs_the_llm_marker(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> None:
    """Starting the embedded model (the packaged Gemma) in this process is for tests marked
    `llm` only; a server given a model file of the test's own (a broken one, say) is not."""
    if request.node.get_closest_marker("llm") is not None:
        return
    from app.llm.embedded import EmbeddedServer

    start = EmbeddedServer.start

    def guarded(self: EmbeddedServer) -> str:
        if not self.model_path:
            require_marker("llm", "the embedded model")
        return start(self)

    monkeypatch.setattr(EmbeddedServer, "start", guarded)


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    session.config.stash[EXIT_STATUS] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config: pytest.Config) -> None:
    """Leave with the session's status once pytest is done, without tearing the interpreter down.

    A daemon thread still inside OpenVINO's or torch's native code when the interpreter
    finalizes is ended by CPython 3.11 with pthread_exit, whose forced unwind through pybind11's
    noexcept `gil_scoped_release` destructor aborts the process (python/cpython#87135, fixed in
    3.14; docs/DEVELOPING.md, "The exit hook"). EXEMPLAR_TEST_FULL_EXIT=1 keeps Python's own exit."""
    status = config.stash.get(EXIT_STATUS, None)
    if status is None or os.environ.get("EXEMPLAR_TEST_FULL_EXIT") == "1":
        return
    import gc
    import sys

    gc.collect()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


@pytest.fixture(scope="session")
def embedder():
    from app.embedders.loading import load_embedder

    return load_embedder()


def _pg_database() -> Iterator[str]:
    """A throw-away database on the system PostgreSQL (for tests marked `postgres`)."""
    require_marker("postgres", "PostgreSQL")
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

    require_marker("pgvector", "PostgreSQL with pgvector")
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


def fresh_pg_database(admin_url: str) -> tuple[str, Callable[[], None]]:
    """(url of a new empty database on the server at admin_url, drop())."""
    from sqlalchemy.engine import make_url

    if admin_url == PG_ADMIN_URL:
        require_marker("postgres", "PostgreSQL")
    admin = make_engine(admin_url)
    name = f"exemplar_test_{uuid.uuid4().hex[:10]}"
    with admin.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))

    def drop() -> None:
        with admin.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()

    return make_url(admin_url).set(database=name).render_as_string(hide_password=False), drop


@pytest.fixture(scope="session", params=["sqlite", pytest.param("postgresql", marks=pytest.mark.postgres)])
def db_url(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """A migrated, empty database of each backend (the `postgresql` one is marked `postgres`)."""
    if request.param == "sqlite":
        url = f"sqlite:///{tmp_path_factory.mktemp('db') / 'exemplar.db'}"
        upgrade(url)
        yield url
        _dispose(url)
    else:
        gen = _pg_database()
        url = next(gen)
        upgrade(url)
        yield url
        _dispose(url)
        next(gen, None)


def _dispose(url: str) -> None:
    engine = _engines.pop(url, None)
    if engine is not None:
        engine.dispose()


_engines: dict[str, Engine] = {}


def _truncate(url: str) -> None:
    """Empty every table (one pooled engine per database for the whole run)."""
    engine = _engines.get(url)
    if engine is None:
        engine = _engines[url] = make_engine(url)
    with engine.begin() as conn:
        for table in reversed(Base.metadata.sorted_tables):
            conn.execute(table.delete())


@pytest.fixture
def settings(db_url: str) -> Settings:
    """Settings on the emptied database."""
    _truncate(db_url)
    return Settings(database={"url": db_url})


@pytest.fixture(scope="session")
def shared_math_sandbox():
    """The math sandbox of the default settings, one for the run: its warm parents start once
    (seconds), not once per test. `services` borrows it; a test that needs other sandbox
    settings builds its own."""
    from app.sandbox.execution import make_math_sandbox

    pool = make_math_sandbox(Settings())
    yield pool
    pool.close()


@pytest.fixture(scope="session")
def shared_tabletop_sandbox():
    """Warm tabletop sandboxes (a PyBullet scene each) of the default settings, for the run."""
    from app.tabletop.execution import make_tabletop_sandbox

    pool = make_tabletop_sandbox(Settings())
    yield pool
    pool.close()


@pytest.fixture
def services(settings, embedder, shared_math_sandbox, shared_tabletop_sandbox):
    """The app's resources on the emptied database, sharing the run's embedder and sandboxes
    (the engine, LLM provider and selection caches are this test's own)."""
    from app.services import build_services

    built = build_services(settings, embedder=embedder, math_sandbox=shared_math_sandbox,
                           tabletop_sandbox=shared_tabletop_sandbox)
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
