"""`exemplar jobs purge | retry`: remove finished jobs past an age, queue a failed job again."""

from __future__ import annotations

import re
from typing import Annotated

import typer

_UNITS = {"s": 1.0, "m": 60.0, "h": 3600.0, "d": 86400.0, "w": 604800.0}
_AGE = re.compile(r"\s*(\d+(?:\.\d+)?)\s*([smhdw]?)\s*")


def parse_age(text: str) -> float:
    """Seconds in an age: a number and a unit s, m, h, d or w (no unit: days).

    >>> parse_age("30d"), parse_age("12h"), parse_age("90m"), parse_age("7"), parse_age("0s")
    (2592000.0, 43200.0, 5400.0, 604800.0, 0.0)
    """
    match = _AGE.fullmatch(text or "")
    if match is None:
        raise ValueError(f"{text!r} is not an age: a number and a unit s, m, h, d or w "
                         "(e.g. 30d, 12h; no unit means days)")
    return float(match.group(1)) * _UNITS[match.group(2) or "d"]


def _queue():
    from app.config import get_settings
    from app.jobs.queue import JobQueue
    from app.store.db import make_engine

    return JobQueue(make_engine(get_settings().database.url))


def purge(
    older_than: Annotated[str, typer.Option(
        help="finished this long ago or more: 30d, 12h, 90m, 45s, 2w (no unit: days)")],
    batch: Annotated[int, typer.Option(min=1, help="jobs removed per transaction")] = 500,
) -> None:
    """Remove finished jobs (succeeded, failed, cancelled), their images and attempts."""
    try:
        seconds = parse_age(older_than)
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--older-than") from None
    queue = _queue()
    try:
        removed = queue.purge(seconds, batch_size=batch)
    finally:
        queue.engine.dispose()
    typer.echo(f"removed {removed} finished job{'s' if removed != 1 else ''} older than "
               f"{older_than.strip()}")


def retry(job_id: Annotated[str, typer.Argument(help="the failed job's id")]) -> None:
    """Queue a failed job for one more attempt (POST /v1/jobs/{id}/retry)."""
    from app.jobs.operations import retry_job

    queue = _queue()
    try:
        job = retry_job(queue, job_id)
    finally:
        queue.engine.dispose()
    typer.echo(f"job {job.id} queued again (attempt {job.attempts + 1} of {job.max_attempts})")
