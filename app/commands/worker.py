"""`exemplar worker`: claim and run jobs until SIGTERM."""

from __future__ import annotations

import logging
from typing import Annotated, Optional

import typer


def worker(
    concurrency: Annotated[Optional[int], typer.Option(
        min=1, help="jobs run at once (default EXEMPLAR_WORKER_CONCURRENCY)")] = None,
    migrate_first: Annotated[bool, typer.Option("--migrate", help="apply migrations first")] = False,
    log_level: Annotated[str, typer.Option(help="DEBUG, INFO, WARNING, ...")] = "INFO",
) -> None:
    """Claim and run jobs (tabletop episodes, augmentation runs) until SIGTERM."""
    from app.config import get_settings
    from app.job_kinds import register_job_kinds
    from app.jobs.worker import run_worker
    from app.services import build_services

    logging.basicConfig(level=log_level.upper(),
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    settings = get_settings()
    if migrate_first:
        from app.store.migrate import upgrade

        upgrade(settings.database_url)
    register_job_kinds()
    with build_services(settings) as services:
        run_worker(services, concurrency=concurrency)
