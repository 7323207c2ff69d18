"""The one command line: ``exemplar serve | migrate | seed | openapi`` (also ``python -m app.cli``)."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path

from app.config import get_settings

COMMANDS: dict[str, tuple[Callable[[argparse.Namespace], int], Callable[[argparse.ArgumentParser], None], str]] = {}


def command(name: str, help_text: str, configure: Callable[[argparse.ArgumentParser], None] = lambda p: None):
    """Register a subcommand; other packages add theirs the same way (worker, tune, …)."""

    def register(fn: Callable[[argparse.Namespace], int]):
        COMMANDS[name] = (fn, configure, help_text)
        return fn

    return register


def _serve_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--host", default=None)
    p.add_argument("--port", type=int, default=None)
    p.add_argument("--migrate", action="store_true", help="apply migrations first")
    p.add_argument("--seed", action="store_true", help="load the built-in seed pools first")


@command("serve", "run the HTTP API", _serve_args)
def serve(args: argparse.Namespace) -> int:
    import uvicorn

    settings = get_settings()
    if args.migrate:
        migrate(args)
    if args.seed:
        seed(args)
    host = args.host or settings.host
    port = args.port or settings.port
    print(f"exemplar listening on http://{host}:{port} (docs: http://{host}:{port}/docs); "
          "stop with Ctrl-C", flush=True)
    uvicorn.run("app.main:create_app", factory=True, host=host, port=port, log_level="info")
    return 0


@command("migrate", "apply database migrations (Alembic upgrade head)")
def migrate(_args: argparse.Namespace) -> int:
    from app.store.migrate import upgrade

    url = get_settings().database_url
    upgrade(url)
    print(f"database at {_redact(url)} is at the latest schema", flush=True)
    return 0


@command("seed", "load the built-in seed pools (idempotent)")
def seed(_args: argparse.Namespace) -> int:
    from app.embeddings import get_embedder
    from app.examples.seeds import load_builtin_seeds
    from app.store.db import make_engine, make_sessionmaker, session_scope

    settings = get_settings()
    engine = make_engine(settings.database_url)
    with session_scope(make_sessionmaker(engine)) as session:
        report = load_builtin_seeds(session, get_embedder(
            settings.embedding_model, batch_size=settings.embedding_batch_size))
    engine.dispose()
    for name, counts in report.items():
        print(f"seed pool {name}: {counts['created']} added, {counts['duplicates']} already there",
              flush=True)
    return 0


def _openapi_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--output", "-o", default="openapi.yaml", help="default: ./openapi.yaml")
    p.add_argument("--check", action="store_true", help="exit 1 if the file is stale")


def render_openapi() -> str:
    import yaml

    from app.main import create_app

    spec = create_app().openapi()
    return yaml.safe_dump(json.loads(json.dumps(spec)), sort_keys=False, allow_unicode=True,
                          width=100)


@command("openapi", "write openapi.yaml from the app", _openapi_args)
def openapi(args: argparse.Namespace) -> int:
    text = render_openapi()
    out = Path(args.output)
    if args.check:
        if not out.exists() or out.read_text() != text:
            print(f"{out} is stale: run `exemplar openapi`", file=sys.stderr)
            return 1
        return 0
    out.write_text(text)
    print(f"wrote {out}")
    return 0


def _redact(url: str) -> str:
    if "@" in url and "://" in url:
        scheme, rest = url.split("://", 1)
        return f"{scheme}://***@{rest.split('@', 1)[1]}"
    return url


def _load_plugins() -> None:
    """Import the modules that register more subcommands, if they exist in this checkout."""
    import importlib

    for module in ("app.jobs.cli", "app.evaluation.cli", "app.selection.cli",
                   "app.augmentation.cli"):
        try:
            importlib.import_module(module)
        except ModuleNotFoundError as exc:
            if exc.name and module.startswith(exc.name):
                continue
            raise


def main(argv: list[str] | None = None) -> int:
    _load_plugins()
    parser = argparse.ArgumentParser(prog="exemplar", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (_fn, configure, help_text) in COMMANDS.items():
        configure(sub.add_parser(name, help=help_text, description=help_text))
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command][0](args) or 0
    except Exception as exc:
        from app.errors import ExemplarError
        from app.store.db import is_missing_schema

        if isinstance(exc, ExemplarError):
            print(f"exemplar {args.command}: {exc.message}", file=sys.stderr)
            return 1
        if not is_missing_schema(exc):
            raise
        print(f"exemplar {args.command}: the database at {_redact(get_settings().database_url)} "
              "has no exemplar tables (or an old schema): run `exemplar migrate` first",
              file=sys.stderr)
        return 2


if __name__ == "__main__":
    # `python -m app.cli`: plugins register on `app.cli`, so let that name be this module.
    sys.modules.setdefault("app.cli", sys.modules[__name__])
    sys.exit(main())
