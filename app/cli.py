"""The command line, `exemplar COMMAND` (also `python -m app.cli`): the command tree.

Each command is a function in a module of `app/commands/`; its typed parameters are its
options. A new command is one function there and one line here.
"""

from __future__ import annotations

import sys

import typer
from typer.exceptions import TyperException

from app.commands import augment, jobs, keys, reembed, server, tune, worker
from app.commands import bench as bench_commands

cli = typer.Typer(name="exemplar", no_args_is_help=True, add_completion=False,
                  pretty_exceptions_enable=False, rich_markup_mode=None,
                  help="Few-shot example store, augmentation, selection and safe execution.")
cli.command(short_help="run the HTTP API")(server.serve)
cli.command(short_help="apply database migrations")(server.migrate)
cli.command(short_help="load the built-in seed pools")(server.seed)
cli.command(short_help="write openapi.yaml from the app")(server.openapi)
cli.command("llm-server", short_help="serve the embedded LLM for the host")(server.llm_server)
cli.command(short_help="claim and run jobs until SIGTERM")(worker.worker)
cli.command(short_help="augment a pool's examples with the LLM")(augment.augment)
cli.command(short_help="tune a pool's selection weights")(tune.tune)
cli.command(short_help="choose a pool's auto strategy by accuracy")(tune.calibrate)
cli.command(short_help="rebuild a pool's vectors with the current encoder")(reembed.reembed)

bench = typer.Typer(no_args_is_help=True, help="The paper's tables as benchmarks.",
                    short_help="the paper's tables as benchmarks")
bench.command("augment", short_help="Table 2: two-shot PoT with augmentations")(
    augment.bench_augment)
bench.command("math", short_help="Table 1: PoT accuracy by strategy (GSM8K, SVAMP)")(
    bench_commands.bench_math)
bench.command("tabletop", short_help="Table 3: robot success by strategy")(
    bench_commands.bench_tabletop)
bench.command("table", short_help="the README's results table from the reports")(
    bench_commands.bench_table)
cli.add_typer(bench, name="bench")

keys_cli = typer.Typer(no_args_is_help=True, help="API keys: create (printed once), list, revoke.")
keys_cli.command("create")(keys.create)
keys_cli.command("list")(keys.list_)
keys_cli.command("revoke")(keys.revoke)
cli.add_typer(keys_cli, name="keys")

jobs_cli = typer.Typer(no_args_is_help=True, help="The job queue: purge old jobs, retry a failed one.")
jobs_cli.command("purge")(jobs.purge)
jobs_cli.command("retry")(jobs.retry)
cli.add_typer(jobs_cli, name="jobs")


def main(argv: list[str] | None = None) -> int:
    """Run one command; its exit code. A service error (unknown pool, ...) prints its message
    (exit 1); a database without our tables says to run `exemplar migrate` (exit 2)."""
    args = sys.argv[1:] if argv is None else list(argv)
    name = next((a for a in args if not a.startswith("-")), "exemplar")
    try:
        result = typer.main.get_command(cli).main(args=args, prog_name="exemplar",
                                                   standalone_mode=False)
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        print("aborted", file=sys.stderr)
        return 1
    except TyperException as exc:  # usage errors: bad or missing options
        exc.show()
        return getattr(exc, "exit_code", 2)
    except Exception as exc:
        from app.config import get_settings
        from app.errors import ExemplarError
        from app.store.db import is_missing_schema, redact_url

        if isinstance(exc, ExemplarError):
            print(f"exemplar {name}: {exc.message}", file=sys.stderr)
            return 1
        if not is_missing_schema(exc):
            raise
        print(f"exemplar {name}: the database at {redact_url(get_settings().database.url)} "
              "has no exemplar tables (or an old schema): run `exemplar migrate` first",
              file=sys.stderr)
        return 2
    return result if isinstance(result, int) else 0


if __name__ == "__main__":
    sys.exit(main())
