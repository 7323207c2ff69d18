"""The command tree: every command listed with one line, usage errors exit 2 with a message."""

from __future__ import annotations

import typer

from app.cli import cli, main


def test_help_lists_every_command_on_one_line(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    commands = typer.main.get_command(cli).commands
    assert {"serve", "migrate", "seed", "openapi", "llm-server", "worker", "augment", "tune",
            "bench"} <= set(commands)
    for name, command in commands.items():
        line = next(line for line in out.splitlines() if line.strip().startswith(name + " "))
        assert command.get_short_help_str(limit=80).strip() in line
        assert "..." not in line


def test_a_missing_option_is_a_usage_error(capsys):
    assert main(["augment"]) == 2
    assert "--pool" in capsys.readouterr().err


def test_bad_stages_name_the_option(capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("EXEMPLAR_DATABASE_URL", f"sqlite:///{tmp_path / 'x.db'}")
    from app.config import get_settings

    get_settings.cache_clear()
    try:
        assert main(["augment", "--pool", "math", "--stages", "1,x"]) == 2
    finally:
        get_settings.cache_clear()
    assert "--stages" in capsys.readouterr().err
