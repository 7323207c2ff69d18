"""`exemplar augment` checks its options as POST /v1/augment checks its body (the same
`AugmentIn` and limits): a bad option exits 2 naming it, before any LLM is started."""

from __future__ import annotations

import pytest

from app.cli import main
from app.config import get_settings


@pytest.fixture
def env_database(tmp_path, monkeypatch):
    monkeypatch.setenv("EXEMPLAR_DATABASE_URL", f"sqlite:///{tmp_path / 'cli.db'}")
    get_settings.cache_clear()
    yield
    get_settings.cache_clear()


@pytest.mark.parametrize("option, value, says", [
    ("--stages", "4", "1, 2 or 3"),
    ("--stages", "1,x", "comma-separated list of integers"),
    ("--iterations", "0", "greater than or equal to 1"),
    ("--retries", "-1", "greater than or equal to 0"),
    ("--iterations", "1000", "EXEMPLAR_AUGMENT_MAX_ITERATIONS"),
    ("--retries", "1000", "EXEMPLAR_AUGMENT_MAX_RETRIES"),
])
def test_a_bad_option_exits_2_naming_it(env_database, capsys, option, value, says):
    assert main(["augment", "--pool", "m", option, value]) == 2
    err = capsys.readouterr().err
    assert f"Invalid value for {option}" in err and says in err
    assert "Traceback" not in err
