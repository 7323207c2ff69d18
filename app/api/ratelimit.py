"""Rate limits that hold across replicas: token buckets in the database (`rate_buckets`).

One statement takes a token, on SQLite and PostgreSQL alike: an ``INSERT ... ON CONFLICT DO
UPDATE ... RETURNING`` that refills the bucket from its last take, takes a token when there is
one and says whether it did. PostgreSQL locks the row for the statement, so two replicas taking
from one bucket at once queue on it and a key gets its limit once, not once per replica.
(`EXEMPLAR_RATE_LIMIT_STORE=process` keeps the buckets in each process instead, as before.)

A refusal is remembered in the process until the bucket can have a token again: a client that
keeps sending past its limit costs a dictionary lookup, not a database write. The clock is the
API hosts' wall clock (keep replicas' clocks in step, as NTP does).

For the routes (app/api/auth.py) and the console (app/ui):

    limits = rate_limits(request)                    # this app's limiter
    await limits.check(f"key:{key_id}", per_minute, who=f"API key {key_id}")   # 429 or nothing
    info = await verify_key_limited(request, key)    # app/api/auth.py: a key check that counts
                                                     # failures per client address
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from fastapi import HTTPException, Request
from sqlalchemy import Engine, Float, Table, bindparam, case, delete
from sqlalchemy.dialects.postgresql import insert as pg_insert
from sqlalchemy.dialects.sqlite import insert as sqlite_insert
from starlette.concurrency import run_in_threadpool

from app.config import Settings
from app.core.ratelimit import FULL_AFTER_S, RateLimiter, wait_s
from app.store.models import RateBucket

_table: Table = RateBucket.__table__  # type: ignore[assignment]
_MEMO_MAX = 100_000
_SWEEP_EVERY_S = 60.0


def _take_statement(insert):  # noqa: ANN001, ANN202 - a dialect's insert(); its statement
    """The upsert that takes a token, built once (its values are bound parameters): refill
    the bucket from its last take (a clock behind the stored one refills nothing), take a token
    when there is one, and return the tokens left and whether it took one."""
    c = _table.c
    now = bindparam("b_now", type_=Float)
    capacity = bindparam("b_capacity", type_=Float)
    elapsed = case((c.at < now, now - c.at), else_=0.0)
    filled = c.tokens + elapsed * bindparam("b_rate", type_=Float)
    level = case((filled > capacity, capacity), else_=filled)
    return (insert(_table)
            .values(bucket=bindparam("b_bucket"), tokens=bindparam("b_first", type_=Float),
                    at=now, granted=True)
            .on_conflict_do_update(index_elements=[c.bucket], set_={
                "tokens": case((level >= 1.0, level - 1.0), else_=level),
                "at": case((c.at < now, now), else_=c.at),
                "granted": level >= 1.0,
            })
            .returning(c.tokens, c.granted))


class DatabaseBuckets:
    """Token buckets in the `rate_buckets` table of `engine`."""

    def __init__(self, engine: Engine, *, clock: Callable[[], float] = time.time) -> None:
        self.engine = engine
        self.clock = clock
        dialect = engine.dialect.name
        if dialect not in ("sqlite", "postgresql"):
            raise ValueError(f"rate limits in the database need SQLite or PostgreSQL, not "
                             f"{dialect}")
        insert = pg_insert if dialect == "postgresql" else sqlite_insert
        self._take = _take_statement(insert)
        self._swept = 0.0
        self._lock = threading.Lock()

    def take(self, bucket: str, per_minute: int) -> float:
        """Take a token: 0.0 when there was one, else the seconds until there is."""
        now = self.clock()
        with self.engine.begin() as conn:
            tokens, granted = conn.execute(self._take, {
                "b_bucket": bucket, "b_now": now, "b_capacity": float(per_minute),
                "b_first": float(per_minute) - 1.0, "b_rate": per_minute / 60.0}).one()
        self._sweep(now)
        return 0.0 if granted else wait_s(tokens, per_minute)

    def _sweep(self, now: float) -> None:
        """Now and then, forget the buckets that are full again (they hold no state)."""
        with self._lock:
            if now - self._swept < _SWEEP_EVERY_S:
                return
            self._swept = now
        with self.engine.begin() as conn:
            conn.execute(delete(_table).where(_table.c.at < now - 2 * FULL_AFTER_S))


class ProcessBuckets:
    """The same buckets in this process only (`EXEMPLAR_RATE_LIMIT_STORE=process`)."""

    def __init__(self) -> None:
        self._limiters: dict[int, RateLimiter] = {}
        self._lock = threading.Lock()

    def take(self, bucket: str, per_minute: int) -> float:
        with self._lock:
            limiter = self._limiters.get(per_minute)
            if limiter is None:
                limiter = self._limiters[per_minute] = RateLimiter(per_minute)
        return limiter.take(bucket, now=time.monotonic())


class RateLimits:
    """The app's rate limits: `take` / `check` a bucket, with refusals remembered in-process."""

    def __init__(self, store: DatabaseBuckets | ProcessBuckets) -> None:
        self.store = store
        self._refused: dict[str, float] = {}  # bucket -> monotonic time it may have a token
        self._lock = threading.Lock()

    @classmethod
    def of(cls, settings: Settings, engine: Engine) -> RateLimits:
        if settings.auth.rate_limit_store == "process":
            return cls(ProcessBuckets())
        return cls(DatabaseBuckets(engine))

    def refused_for(self, bucket: str) -> float:
        """Seconds this process knows `bucket` has no token for (no I/O): 0.0 when unknown."""
        with self._lock:
            until = self._refused.get(bucket)
        if until is None:
            return 0.0
        left = until - time.monotonic()
        if left <= 0:
            with self._lock:
                self._refused.pop(bucket, None)
            return 0.0
        return left

    async def take(self, bucket: str, per_minute: int) -> float:
        """Take a token (database I/O off the event loop): 0.0, or the seconds to wait."""
        if per_minute <= 0:
            return 0.0
        known = self.refused_for(bucket)
        if known > 0:
            return known
        wait = await run_in_threadpool(self.store.take, bucket, per_minute)
        if wait > 0:
            with self._lock:
                if len(self._refused) >= _MEMO_MAX:
                    self._refused.clear()
                self._refused[bucket] = time.monotonic() + wait
        return wait

    async def check(self, bucket: str, per_minute: int, *, who: str,
                    what: str = "requests") -> None:
        """Take a token or raise 429 (with Retry-After) naming `who` and the limit."""
        wait = await self.take(bucket, per_minute)
        if wait > 0:
            raise too_many(who, per_minute, wait, what)


def too_many(who: str, per_minute: int, wait: float, what: str = "requests") -> HTTPException:
    retry = max(1, math.ceil(wait))
    return HTTPException(429, f"{who} sent more than {per_minute} {what} a minute; retry in "
                         f"{retry} s", headers={"Retry-After": str(retry)})


def rate_limits(request: Request) -> RateLimits:
    """This app's `RateLimits` (made on first use)."""
    state = request.app.state
    limits = getattr(state, "rate_limits", None)
    if limits is None:
        services = state.services
        limits = state.rate_limits = RateLimits.of(services.settings, services.engine)
    return limits
