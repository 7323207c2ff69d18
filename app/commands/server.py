"""`exemplar serve | migrate | seed | openapi | llm-server`: run and set up the service."""

from __future__ import annotations

import json
import logging
import os
from pathlib import Path
from typing import Annotated

import typer

from app.config import get_settings, trusted_proxy_list
from app.store.db import redact_url


def serve(
    host: Annotated[str | None, typer.Option(help="default EXEMPLAR_HOST")] = None,
    port: Annotated[int | None, typer.Option(help="default EXEMPLAR_PORT")] = None,
    migrate_first: Annotated[bool, typer.Option("--migrate", help="apply migrations first")] = False,
    seed_first: Annotated[bool, typer.Option("--seed", help="load the built-in seed pools first")] = False,
) -> None:
    """Run the HTTP API."""
    import uvicorn

    settings = get_settings()
    if migrate_first:
        migrate()
    if seed_first:
        seed()
    host = host or settings.server.host
    port = port or settings.server.port
    # The app decides whether it needs API keys from the host it listens on (app/api/auth.py).
    os.environ["EXEMPLAR_HOST"] = host
    get_settings.cache_clear()
    settings = get_settings()
    from app.api.auth import auth_required
    from app.logs import configure_logging

    configure_logging(settings.server.log_format, settings.server.log_level)
    log = logging.getLogger("exemplar.serve")
    log.info(isolation_banner())
    keys = ("on: clients send `Authorization: Bearer <key>` (`exemplar keys create`)"
            if auth_required(settings) else f"off (EXEMPLAR_AUTH={settings.auth.mode}, loopback)")
    proxies = settings.auth.trusted_proxies or "none (EXEMPLAR_TRUSTED_PROXIES)"
    log.info(f"exemplar listening on http://{host}:{port} (console: http://{host}:{port}/ui, "
             f"docs: http://{host}:{port}/docs); API keys {keys}; proxy headers trusted from "
             f"{proxies}; stop with Ctrl-C")
    # X-Forwarded-For is believed from EXEMPLAR_TRUSTED_PROXIES only (uvicorn's default trusts
    # 127.0.0.1: any local process, or a client behind a proxy that passes the header on,
    # could then pick its own address and its own rate-limit bucket).
    trusted = trusted_proxy_list(settings.auth.trusted_proxies)
    uvicorn.run("app.main:create_app", factory=True, host=host, port=port,
                log_level=settings.server.log_level.lower(), log_config=None, access_log=False,
                proxy_headers=bool(trusted), forwarded_allow_ips=",".join(trusted) or None)


def isolation_banner() -> str:
    """What isolation the sandbox will give here, and how to get more when bubblewrap is missing."""
    from app.sandbox import isolation_status

    status = isolation_status()
    line = f"sandbox isolation: {status['level']}"
    if not status.get("bubblewrap"):
        line += ("; bubblewrap is missing or does not work here, so programs run without "
                 "namespaces or a read-only filesystem. Install it with: apt-get install -y bubblewrap")
    return line


def migrate() -> None:
    """Apply database migrations (Alembic upgrade head)."""
    from app.services import migrate_database

    settings = get_settings()
    url = settings.database.url
    # What this process applied, from Alembic's own records (replicas migrating at once take
    # turns: only the one that ran a revision says it did).
    steps = _AppliedSteps()
    alembic_log = logging.getLogger("alembic.runtime.migration")
    level, propagate = alembic_log.level, alembic_log.propagate
    alembic_log.setLevel(logging.INFO)
    alembic_log.propagate = False
    alembic_log.addHandler(steps)
    try:
        migrate_database(settings)
    finally:
        alembic_log.removeHandler(steps)
        alembic_log.setLevel(level)
        alembic_log.propagate = propagate
    where, head = redact_url(url), _schema_revision(url)
    if not steps.applied:
        print(f"database at {where} is already at the latest schema ({head}): nothing to do",
              flush=True)
    elif not steps.applied[0]:
        print(f"created the exemplar database at {where} (schema {head})", flush=True)
    else:
        print(f"upgraded the database at {where} from schema {steps.applied[0]} to {head}",
              flush=True)


class _AppliedSteps(logging.Handler):
    """Collects the revision each "Running upgrade A -> B" step started from ("" for none)."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.applied: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        step = record.args[0] if isinstance(record.args, tuple) and record.args else None
        if step is not None and hasattr(step, "from_revisions_no_deps"):
            self.applied.append(",".join(step.from_revisions_no_deps))


def _schema_revision(url: str) -> str | None:
    """The Alembic revision the database is at."""
    from sqlalchemy import inspect, text

    from app.store.db import make_engine

    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            if not inspect(conn).has_table("alembic_version"):
                return None
            return conn.execute(text("SELECT version_num FROM alembic_version")).scalar()
    finally:
        engine.dispose()


def seed() -> None:
    """Load the built-in seed pools (idempotent)."""
    from app.examples.seeds import load_builtin_seeds
    from app.services import build_services
    from app.store.db import session_scope

    with build_services() as services, session_scope(services.sessions) as session:
        report = load_builtin_seeds(session, services.embedder)
    for name, counts in report.items():
        print(f"seed pool {name}: {counts['created']} added, {counts['duplicates']} already there",
              flush=True)


def render_openapi() -> str:
    import yaml

    from app.main import create_app

    spec = create_app().openapi()
    return yaml.safe_dump(json.loads(json.dumps(spec)), sort_keys=False, allow_unicode=True,
                          width=100)


def openapi(
    output: Annotated[Path, typer.Option("--output", "-o", help="where to write it")] =
        Path("openapi.yaml"),
    check: Annotated[bool, typer.Option("--check", help="exit 1 if the file is stale")] = False,
) -> None:
    """Write openapi.yaml from the app."""
    text = render_openapi()
    if check:
        if not output.exists() or output.read_text() != text:
            typer.echo(f"{output} is stale: run `exemplar openapi`", err=True)
            raise typer.Exit(1)
        return
    output.write_text(text)
    print(f"wrote {output}")


def llm_server(
    port: Annotated[int, typer.Option(help="port to serve on")] = 8931,
    host: Annotated[str, typer.Option(help="address to listen on (0.0.0.0 in a container)")] =
        "127.0.0.1",
) -> None:
    """Serve the embedded LLM (Gemma 3 270M) on a port until stopped, for the API and
    the workers to share (`make run` starts one; point EXEMPLAR_LLM_BASE_URL at it). This
    process becomes the server (exec), so it costs no extra Python process."""
    from app.llm.embedded import EmbeddedServer

    s = get_settings()
    server = EmbeddedServer(s.llm.embedded_model_path or None, n_threads=s.llm.embedded_threads,
                            n_ctx=s.llm.embedded_ctx, port=port,
                            extra_buffers=s.llm.embedded_extra_buffers, host=host)
    from app.logs import configure_logging

    configure_logging(s.server.log_format, s.server.log_level)
    command = server.command()
    logging.getLogger("exemplar.llm").info(
        f"embedded LLM {server.model} on {server.base_url}; use "
        f"EXEMPLAR_LLM_BASE_URL={server.base_url} EXEMPLAR_LLM_DIALECT=llama_cpp")
    # The server process logs in the same format (app/llm/serve_embedded.py reads these).
    env = {**server.environment(), "EXEMPLAR_LOG_FORMAT": s.server.log_format,
           "EXEMPLAR_LOG_LEVEL": s.server.log_level}
    os.execve(command[0], command, env)
