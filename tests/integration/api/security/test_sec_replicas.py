"""Limits that hold across replicas: two `exemplar serve` processes on one database (SQLite
file and PostgreSQL) give a key its rate limit and its job limit once, not once per replica."""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor

import httpx

from tests.integration.api.security.attack import bearer, exemplar_serve, new_key

PER_MINUTE = 6
MAX_JOBS = 2


def test_two_replicas_share_rate_limits_and_job_limits(db_url, settings):
    reader, writer = new_key(db_url, scope="read"), new_key(db_url, scope="write")
    env = {"EXEMPLAR_AUTH": "on", "EXEMPLAR_RATE_LIMIT_PER_MINUTE": str(PER_MINUTE),
           "EXEMPLAR_MAX_ACTIVE_JOBS_PER_KEY": str(MAX_JOBS),
           "EXEMPLAR_RATE_LIMIT_FAILED_AUTH_PER_MINUTE": "3"}
    with exemplar_serve(db_url, **env) as one, exemplar_serve(db_url, **env) as two:
        replicas = [one.base_url, two.base_url]

        # Rate limit: requests alternate between the replicas. Per process, each had its own
        # bucket and the key got 2 x 6. A bucket refills one token per 10 s: at most one more.
        codes = [httpx.get(f"{replicas[i % 2]}/v1/pools", headers=bearer(reader),
                           timeout=30).status_code for i in range(4 * PER_MINUTE)]
        assert set(codes) == {200, 429}
        assert PER_MINUTE <= codes.count(200) <= PER_MINUTE + 1, codes

        # Job limit: one write key enqueues at once through both replicas; the count and the
        # insert of each enqueue hold the key, so exactly MAX_JOBS get in.
        r = httpx.post(f"{one.base_url}/v1/pools", json={"name": "P", "domain": "math"},
                       headers=bearer(writer), timeout=30)
        assert r.status_code == 201, r.text
        attempts = PER_MINUTE - 1  # what is left of the key's bucket
        start = threading.Barrier(attempts)

        def enqueue(i: int) -> httpx.Response:
            with httpx.Client(base_url=replicas[i % 2], timeout=60) as client:
                start.wait()
                return client.post("/v1/pools/P/reembed", headers=bearer(writer))

        with ThreadPoolExecutor(attempts) as pool:
            answers = list(pool.map(enqueue, range(attempts)))
        statuses = sorted(a.status_code for a in answers)
        assert statuses == [202] * MAX_JOBS + [429] * (attempts - MAX_JOBS), \
            [(a.status_code, a.text[:120]) for a in answers]
        for answer in answers:
            if answer.status_code == 429:
                assert "jobs queued or running" in answer.json()["detail"]

        # Failed keys: the failure bucket of an address is shared as well.
        guesses = [httpx.get(f"{replicas[i % 2]}/v1/pools", timeout=30,
                             headers=bearer(f"exk_{i:012x}_{'A' * 43}")).status_code
                   for i in range(6)]
        assert guesses == [401, 401, 401, 429, 429, 429]
