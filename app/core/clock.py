"""The service's one clock: every time it stores or compares is an aware UTC datetime.

SQLite has no time zone type, so a ``DateTime(timezone=True)`` column comes back from it naive;
the service wrote it as UTC, so a naive value is read as UTC (`as_utc`).

>>> utcnow().tzinfo is UTC
True
>>> as_utc(datetime(2026, 1, 1, 12)).isoformat()
'2026-01-01T12:00:00+00:00'
>>> from datetime import timedelta, timezone
>>> as_utc(datetime(2026, 1, 1, 12, tzinfo=timezone(timedelta(hours=2)))).isoformat()
'2026-01-01T10:00:00+00:00'
>>> as_utc(None) is None
True
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import overload

__all__ = ["UTC", "as_utc", "utcnow"]


def utcnow() -> datetime:
    """Now, aware, in UTC."""
    return datetime.now(UTC)


@overload
def as_utc(value: datetime) -> datetime: ...


@overload
def as_utc(value: None) -> None: ...


def as_utc(value: datetime | None) -> datetime | None:
    """`value` in UTC: a naive one is taken as UTC (that is how the service writes them), an
    aware one is converted; None stays None."""
    if value is None:
        return None
    if value.tzinfo is None:
        return value.replace(tzinfo=UTC)
    return value.astimezone(UTC)
