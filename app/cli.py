"""The command line, `exemplar COMMAND` (also `python -m app.cli`): the command tree.

Each command is a function in a module of `app/commands/`; its typed parameters are its
options. A new command is one function there and one line here.
"""

from __future__ import annotations

import sys

import click
import typer

from app.commands import augment, bench as bench_commands, service, tune, worker

cli = typer.Typer(name="exemplar", no_args_is_help=True, add_completion=False,
                  pretty_exceptions_enable=False, rich_markup_mode=None,
                  help="Few-shot example store, augmentation, selection and safe execution.")
cli.command()(service.serve)
cli.command()(service.migrate)
cli.command()(service.seed)
cli.command()(service.openapi)
cli.command("llm-server")(service.llm_server)
cli.command()(worker.worker)
cli.command()(augment.augment)
cli.command()(tune.tune)

bench = typer.Typer(no_args_is_help=True, help="The paper's tables as benchmarks.")
bench.command("augment")(augment.bench_augment)
bench.command("math")(bench_commands.bench_math)
bench.command("tabletop")(bench_commands.bench_tabletop)
cli.add_typer(bench, name="bench")


def main(argv: list[str] | None = None) -> int:
    """Run one command; its exit code. A service error (unknown pool, ...) prints its message
    (exit 1); a database without our tables says to run `exemplar migrate` (exit 2)."""
    args = sys.argv[1:] if argv is None else list(argv)
    name = next((a for a in args if not a.startswith("-")), "exemplar")
    try:
        result = typer.main.get_command(cli).main(args=args, prog_name="exemplar",
                                                   standalone_mode=False)
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except click.exceptions.Abort:
        print("aborted", file=sys.stderr)
        return 1
    except Exception as exc:
        from app.config import get_settings
        from app.errors import ExemplarError
        from app.store.db import is_missing_schema, redact_url

        if isinstance(exc, ExemplarError):
            print(f"exemplar {name}: {exc.message}", file=sys.stderr)
            return 1
        if not is_missing_schema(exc):
            raise
        print(f"exemplar {name}: the database at {redact_url(get_settings().database_url)} "
              "has no exemplar tables (or an old schema): run `exemplar migrate` first",
              file=sys.stderr)
        return 2
    return result if isinstance(result, int) else 0


if __name__ == "__main__":
    sys.exit(main())
