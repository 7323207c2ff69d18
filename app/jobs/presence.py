"""Which workers are running: each `exemplar worker` registers itself, refreshes its row at
every heartbeat and removes it when it stops; /readyz lists the ones seen lately."""

from __future__ import annotations

import os
import socket
from datetime import timedelta
from typing import TYPE_CHECKING, Any

from sqlalchemy import delete, select
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Session

from app.core.clock import as_utc, utcnow
from app.store.models import WorkerRow

if TYPE_CHECKING:
    from app.services import Services

# A worker not seen for this long is left out of /readyz (it heartbeats every lease/3).
STALE_AFTER_S = 120.0


def register(engine: Engine, worker_id: str, *, kinds: list[str], concurrency: int,
             llm_endpoint: str) -> None:
    with Session(engine) as session, session.begin():
        session.merge(WorkerRow(id=worker_id, host=socket.gethostname(), pid=os.getpid(),
                                kinds=list(kinds), concurrency=concurrency,
                                llm_endpoint=llm_endpoint, started_at=utcnow(), seen_at=utcnow()))


def touch(engine: Engine, worker_id: str, *, llm_endpoint: str | None = None) -> None:
    with Session(engine) as session, session.begin():
        row = session.get(WorkerRow, worker_id)
        if row is not None:
            row.seen_at = utcnow()
            if llm_endpoint is not None:
                row.llm_endpoint = llm_endpoint


def unregister(engine: Engine, worker_id: str) -> None:
    with Session(engine) as session, session.begin():
        session.execute(delete(WorkerRow).where(WorkerRow.id == worker_id))


def recent_workers(services: Services, within_s: float = STALE_AFTER_S) -> list[dict[str, Any]]:
    """The workers seen within `within_s`, newest first; [] when the table cannot be read."""
    try:
        with services.sessions() as session:
            rows = session.scalars(select(WorkerRow).where(
                WorkerRow.seen_at >= utcnow() - timedelta(seconds=within_s))
                .order_by(WorkerRow.started_at.desc())).all()
    except Exception:  # noqa: BLE001 - readiness must answer even on an old schema
        return []
    now = utcnow()
    return [{"id": r.id, "host": r.host, "pid": r.pid, "kinds": list(r.kinds or []),
             "concurrency": r.concurrency, "llm_endpoint": r.llm_endpoint,
             "seen_s_ago": round((now - as_utc(r.seen_at)).total_seconds(), 1)} for r in rows]
