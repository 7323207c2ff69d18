"""The database token buckets (app/api/ratelimit.py) on SQLite and PostgreSQL, with the clock
passed in: a burst of a minute's worth, refill at the rate, no refill from a clock that went
back, and the wait a refusal names."""

from __future__ import annotations

from app.api.ratelimit import DatabaseBuckets
from app.store.db import make_engine


def test_database_buckets_burst_refill_and_wait(db_url, settings):
    engine = make_engine(db_url)
    now = [1_000_000.0]
    buckets = DatabaseBuckets(engine, clock=lambda: now[0])
    try:
        assert [buckets.take("key:a", 3) for _ in range(3)] == [0.0, 0.0, 0.0]
        assert round(buckets.take("key:a", 3), 6) == 20.0  # one token per 20 s
        assert buckets.take("key:b", 3) == 0.0  # another bucket is untouched
        now[0] += 10.0
        assert round(buckets.take("key:a", 3), 6) == 10.0
        now[0] -= 500.0  # a replica whose clock is behind refills nothing
        assert round(buckets.take("key:a", 3), 6) == 10.0
        now[0] += 510.0
        assert buckets.take("key:a", 3) == 0.0
        assert buckets.take("key:a", 3) > 0
        now[0] += 3600.0  # unused for an hour: full again, at most a minute's worth
        assert [buckets.take("key:a", 3) for _ in range(4)][-1] > 0
    finally:
        engine.dispose()
