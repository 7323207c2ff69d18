"""The tiers of tests/conftest.py: markers by directory and by fixture, and the refusal of a unit
test that asks for a database, a server or a model (at collection, before anything runs)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace

import pytest

from tests import conftest

TESTS = Path(conftest.__file__).resolve().parent


def _fixturedef(module: str) -> SimpleNamespace:
    return SimpleNamespace(func=SimpleNamespace(__module__=module))


@dataclass
class FakeItem:
    """What the collection hook reads of a pytest item."""

    path: Path
    fixturenames: list[str]
    params: dict[str, object] | None = None
    defined_in: str = "tests.conftest"
    markers: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.nodeid = f"{self.path.relative_to(TESTS)}::test_x"
        self._fixtureinfo = SimpleNamespace(
            name2fixturedefs={name: [_fixturedef(self.defined_in)] for name in self.fixturenames})
        if self.params is not None:
            self.callspec = SimpleNamespace(params=self.params)

    def add_marker(self, marker: object) -> None:
        self.markers.append(getattr(marker, "name", marker))


def _collect(*items: FakeItem) -> None:
    conftest.pytest_collection_modifyitems(config=None, items=list(items))


def test_directory_gives_the_unit_or_integration_marker():
    unit = FakeItem(TESTS / "unit" / "x" / "test_a.py", ["tmp_path"])
    integration = FakeItem(TESTS / "integration" / "x" / "test_b.py", ["tmp_path"])
    _collect(unit, integration)
    assert unit.markers == ["unit"]
    assert integration.markers == ["integration"]


def test_fixtures_and_the_postgresql_param_give_their_tier():
    llm = FakeItem(TESTS / "integration" / "x" / "test_a.py", ["embedded_llm_env"], defined_in="tests.llm_fixtures")
    pg = FakeItem(TESTS / "integration" / "x" / "test_b.py", ["db_url"], params={"db_url": "postgresql"})
    sqlite = FakeItem(TESTS / "integration" / "x" / "test_b.py", ["db_url"], params={"db_url": "sqlite"})
    vector = FakeItem(TESTS / "integration" / "x" / "test_c.py", ["pgvector_server"])
    _collect(llm, pg, sqlite, vector)
    assert "llm" in llm.markers
    assert "postgres" in pg.markers and "postgres" not in sqlite.markers
    assert "pgvector" in vector.markers


def test_a_unit_test_that_asks_for_a_database_or_the_model_is_refused_at_collection():
    for name in ("db_url", "services", "client", "embedder", "llm", "embedded_llm_server"):
        module = "tests.llm_fixtures" if "llm" in name else "tests.conftest"
        item = FakeItem(TESTS / "unit" / "x" / "test_a.py", [name], defined_in=module)
        with pytest.raises(pytest.UsageError, match=name):
            _collect(item)


def test_a_fixture_of_the_same_name_defined_by_the_unit_tests_themselves_is_allowed():
    item = FakeItem(TESTS / "unit" / "x" / "test_a.py", ["settings"], defined_in="tests.unit.x.conftest")
    _collect(item)
    assert item.markers == ["unit"]


def test_reaching_postgresql_or_the_model_without_the_marker_fails_the_test(monkeypatch):
    unmarked = SimpleNamespace(nodeid="tests/integration/x/test_a.py::test_x", get_closest_marker=lambda name: None)
    monkeypatch.setitem(conftest._current, "item", unmarked)
    with pytest.raises(pytest.fail.Exception, match="not marked @pytest.mark.postgres"):
        conftest.require_marker("postgres", "PostgreSQL")
    marked = SimpleNamespace(nodeid=unmarked.nodeid, get_closest_marker=lambda name: object())
    monkeypatch.setitem(conftest._current, "item", marked)
    conftest.require_marker("postgres", "PostgreSQL")
