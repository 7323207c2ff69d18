"""`exemplar keys create | list | revoke`: API keys (the database keeps only their hashes)."""

from __future__ import annotations

from typing import Annotated

import typer

from app.keys import SCOPES


def _sessions():
    from app.config import get_settings
    from app.store.db import make_engine, make_sessionmaker

    engine = make_engine(get_settings().database.url)
    return engine, make_sessionmaker(engine)


def create(
    scope: Annotated[str, typer.Option(help="read (GET), write (read + changes) or admin "
                                             "(write + key management)")],
    name: Annotated[str, typer.Option(help="who or what will use it")] = "",
) -> None:
    """Create an API key and print it: the only time it is shown."""
    from app.keys import create_key

    if scope not in SCOPES:
        raise typer.BadParameter(f"one of {', '.join(SCOPES)}", param_hint="--scope")
    engine, sessions = _sessions()
    try:
        with sessions() as session:
            key, info = create_key(session, scope=scope, name=name)
    finally:
        engine.dispose()
    typer.echo(key)
    typer.echo(f"key {info.id} ({info.scope}{', ' + info.name if info.name else ''}) created; "
               "it is shown only now: send it as `Authorization: Bearer <key>` or "
               "`X-API-Key: <key>`", err=True)


def list_(
    all_: Annotated[bool, typer.Option("--all", help="include revoked keys")] = False,
) -> None:
    """List API keys: id, scope, name, created, revoked (never the keys)."""
    from app.keys import list_keys

    engine, sessions = _sessions()
    try:
        with sessions() as session:
            infos = list_keys(session, include_revoked=all_)
    finally:
        engine.dispose()
    for info in infos:
        revoked = f"revoked {info.revoked_at:%Y-%m-%d %H:%M}" if info.revoked_at else "active"
        created = f"{info.created_at:%Y-%m-%d %H:%M}" if info.created_at else "-"
        typer.echo(f"{info.id}  {info.scope:<5}  {created}  {revoked}  {info.name}")


def revoke(
    key_id: Annotated[str, typer.Argument(help="the key's id (as `keys list` shows) or the key")],
) -> None:
    """Revoke an API key (other processes stop accepting it within 5 s)."""
    from app.keys import revoke_key

    engine, sessions = _sessions()
    try:
        with sessions() as session:
            info = revoke_key(session, key_id)
    finally:
        engine.dispose()
    typer.echo(f"key {info.id} revoked")
