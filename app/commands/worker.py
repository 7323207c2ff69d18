"""`exemplar worker`: claim and run jobs until SIGTERM."""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Annotated

import typer

if TYPE_CHECKING:
    from app.config import Settings
    from app.telemetry import Tracing


def worker(
    concurrency: Annotated[int | None, typer.Option(
        min=1, help="jobs run at once (default EXEMPLAR_WORKER_CONCURRENCY)")] = None,
    migrate_first: Annotated[bool, typer.Option("--migrate", help="apply migrations first")] = False,
    log_level: Annotated[str | None, typer.Option(
        help="DEBUG, INFO, WARNING, ... (default EXEMPLAR_LOG_LEVEL)")] = None,
    metrics_port: Annotated[int | None, typer.Option(
        min=0, max=65535, help="serve this worker's Prometheus metrics on this port of "
        "EXEMPLAR_HOST (default EXEMPLAR_WORKER_METRICS_PORT; 0: none)")] = None,
) -> None:
    """Claim and run jobs (tabletop episodes, augmentation runs) until SIGTERM."""
    from app import telemetry
    from app.config import get_settings
    from app.job_kinds import register_job_kinds
    from app.logs import configure_logging

    settings = get_settings()
    configure_logging(settings.server.log_format, log_level or settings.server.log_level)
    if migrate_first:
        from app.services import migrate_database

        migrate_database(settings)
    register_job_kinds()
    # Traces when OTEL_EXPORTER_OTLP_ENDPOINT is set: each job continues its request's trace.
    tracing = telemetry.setup("exemplar-worker")
    try:
        _serve(settings, concurrency, metrics_port, tracing)
    finally:
        telemetry.shutdown()  # flushes the last spans


def _serve(settings: Settings, concurrency: int | None, metrics_port: int | None,
           tracing: Tracing | None) -> None:
    from app.jobs.worker import run_worker
    from app.services import build_services

    with build_services(settings) as services:
        if tracing is not None:
            tracing.instrument_engine(services.engine)
        port = settings.worker.metrics_port if metrics_port is None else metrics_port
        if port:
            from app.metrics import serve_metrics

            serve_metrics(port, settings.server.host, engine=services.engine)
            logging.getLogger("exemplar.worker").info(
                "worker metrics at http://%s:%d/metrics", settings.server.host, port)
        run_worker(services, concurrency=concurrency)
