"""Token buckets (no I/O; the clock is passed in): `RateLimiter` keeps one per client in this
process; `app.api.ratelimit` keeps them in the database, for every replica, with the same rule
(`refill`, `wait_s`).

Each bucket holds up to `per_minute` tokens and refills at `per_minute / 60` a second; a request
takes one. A client may therefore burst a minute's worth of requests, then goes at the rate.

>>> limiter = RateLimiter(per_minute=2)
>>> limiter.take("k", now=0.0), limiter.take("k", now=0.0), limiter.take("k", now=0.0)
(0.0, 0.0, 30.0)
>>> limiter.take("k", now=30.0)
0.0
"""

from __future__ import annotations

import threading

# Every bucket is full again after this long unused, whatever its rate: such a row carries no
# state and may be forgotten.
FULL_AFTER_S = 60.0


def refill(tokens: float, at: float, now: float, per_minute: int) -> float:
    """The tokens of a bucket that held `tokens` at `at`, at `now` (a clock that went back
    refills nothing).

    >>> refill(0.0, at=0.0, now=30.0, per_minute=2), refill(1.5, at=0.0, now=60.0, per_minute=2)
    (1.0, 2.0)
    """
    return min(float(per_minute), tokens + max(0.0, now - at) * per_minute / 60.0)


def wait_s(tokens: float, per_minute: int) -> float:
    """Seconds until a bucket holding `tokens` (< 1) has one.

    >>> wait_s(0.5, per_minute=60)
    0.5
    """
    return max(0.0, (1.0 - tokens) * 60.0 / per_minute)


class RateLimiter:
    def __init__(self, per_minute: int, *, max_clients: int = 100_000) -> None:
        if per_minute < 1:
            raise ValueError("per_minute must be >= 1")
        self.capacity = float(per_minute)
        self.rate_per_s = per_minute / 60.0
        self.max_clients = max_clients
        self._buckets: dict[str, tuple[float, float]] = {}  # client -> (tokens, at)
        self._lock = threading.Lock()

    def take(self, client: str, *, now: float) -> float:
        """Take a token for `client`: 0.0 when it may go on, else the seconds until it may."""
        with self._lock:
            tokens, at = self._buckets.get(client, (self.capacity, now))
            tokens = min(self.capacity, tokens + (now - at) * self.rate_per_s)
            if tokens >= 1.0:
                self._store(client, tokens - 1.0, now)
                return 0.0
            self._store(client, tokens, now)
            return (1.0 - tokens) / self.rate_per_s

    def _store(self, client: str, tokens: float, now: float) -> None:
        if client not in self._buckets and len(self._buckets) >= self.max_clients:
            # Full buckets carry no state worth keeping: forget those first, then everyone.
            full = [c for c, (t, a) in self._buckets.items()
                    if t + (now - a) * self.rate_per_s >= self.capacity]
            for c in full or list(self._buckets):
                del self._buckets[c]
        self._buckets[client] = (tokens, now)
