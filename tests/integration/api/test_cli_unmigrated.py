"""A command run against a database that was never migrated says to run `exemplar migrate`
(exit 2), on both backends, rather than ending in SQLAlchemy's "no such table" traceback."""

from __future__ import annotations

import pytest

from app.cli import main
from app.config import get_settings
from tests.conftest import _pg_database


@pytest.fixture(params=["sqlite", "postgresql"])
def unmigrated_url(request, tmp_path):
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'never-migrated.db'}"
        return
    gen = _pg_database()
    yield next(gen)
    next(gen, None)


@pytest.fixture
def env_database(unmigrated_url, monkeypatch):
    monkeypatch.setenv("EXEMPLAR_DATABASE_URL", unmigrated_url)
    get_settings.cache_clear()
    yield unmigrated_url
    get_settings.cache_clear()


def test_augment_on_an_unmigrated_database_says_to_migrate(env_database, capsys):
    assert main(["augment", "--pool", "math"]) == 2
    err = capsys.readouterr().err
    assert "run `exemplar migrate` first" in err
    assert "Traceback" not in err


def test_after_migrate_the_same_command_gets_past_the_schema(env_database, capsys):
    assert main(["migrate"]) == 0
    capsys.readouterr()
    # The schema is there now: the command stops at the missing pool, with the service's message.
    assert main(["augment", "--pool", "math"]) == 1
    err = capsys.readouterr().err
    assert "pool 'math' not found" in err
    assert "exemplar migrate" not in err
