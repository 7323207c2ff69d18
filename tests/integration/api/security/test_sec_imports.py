"""Imports under abuse: a record limit, a time limit, batches that do not hold the database's
write lock for the whole file, and an import that stops when its client goes away (uvicorn on
loopback through `live_url`, both databases)."""

from __future__ import annotations

import json
import socket
import threading
import time
from urllib.parse import urlsplit

import httpx
import pytest

from tests.integration.api.security.attack import error

BATCH = 10


@pytest.fixture
def settings(settings):
    return settings.override(limits={"max_import_records": 400, "import_batch_examples": BATCH})


def _file(n: int, start: int = 0) -> bytes:
    return b"".join(json.dumps({"question": f"How much is {i} plus {i}?",
                                "answer": f"ans = {i} + {i}"}).encode() + b"\n"
                    for i in range(start, start + n))


def _count(api: httpx.Client) -> int:
    return len(api.get("/v1/pools/P/examples", params={"limit": 500}).json()["items"])


@pytest.fixture
def api(live_url):
    with httpx.Client(base_url=live_url, timeout=120) as client:
        assert client.post("/v1/pools", json={"name": "P", "domain": "math"}).status_code == 201
        yield client


def test_more_records_than_the_limit_is_413_and_writes_nothing(api):
    detail = error(api.post("/v1/pools/P/import", content=_file(401)), 413)
    assert "EXEMPLAR_MAX_IMPORT_RECORDS" in detail and "400" in detail
    assert _count(api) == 0
    # The report's file: a million tiny lines. Refused at record 401, long before the end.
    million = b'{"question": "q", "answer": "a"}\n' * 400_000
    assert "EXEMPLAR_MAX_IMPORT_RECORDS" in error(api.post("/v1/pools/P/import", content=million),
                                                  413)
    assert _count(api) == 0


def test_an_import_past_its_time_limit_stops_between_batches(live_url, app, api):
    app.state.services.settings.limits.import_timeout_s = 1e-6
    try:
        detail = error(api.post("/v1/pools/P/import", content=_file(35)), 413)
    finally:
        app.state.services.settings.limits.import_timeout_s = 600.0
    assert "EXEMPLAR_IMPORT_TIMEOUT_S" in detail and f"{BATCH} of 35 records" in detail
    assert _count(api) == BATCH  # the first batch stays: each batch is its own transaction
    again = api.post("/v1/pools/P/import", content=_file(35))
    assert again.status_code == 200, again.text
    assert again.json() == {"format": "jsonl", "records": 35, "created": 35 - BATCH,
                            "duplicates": BATCH, "header_set": False, "rejected": [],
                            "dry_run": False}


def test_other_writes_go_on_while_an_import_runs(api):
    """Each batch holds the write lock for its inserts only: a write of another client lands
    while the import is still running (it waited for the whole file before)."""
    result: dict[str, httpx.Response] = {}
    importer = threading.Thread(target=lambda: result.update(
        r=api.post("/v1/pools/P/import", content=_file(300))))
    importer.start()
    try:
        while _count(api) == 0:
            assert importer.is_alive(), result["r"].text
            time.sleep(0.05)
        created = api.post("/v1/pools", json={"name": "meanwhile", "domain": "math"})
        assert created.status_code == 201
        assert importer.is_alive(), "the import ended before the other write got through"
    finally:
        importer.join(timeout=600)
    assert result["r"].status_code == 200 and result["r"].json()["created"] == 300


def test_an_import_stops_when_its_client_goes_away(live_url, api):
    body = _file(400)
    parts = urlsplit(live_url)
    with socket.create_connection((parts.hostname, parts.port)) as sock:
        sock.sendall(b"POST /v1/pools/P/import HTTP/1.1\r\nHost: x\r\n"
                     b"Content-Type: application/x-ndjson\r\n"
                     b"Content-Length: " + str(len(body)).encode() + b"\r\n\r\n" + body)
        while _count(api) == 0:  # the first batch is written...
            time.sleep(0.02)
    # ...and the client leaves. The import stops at the next batch boundary.
    seen = [-1, _count(api)]
    while seen[-1] != seen[-2]:
        time.sleep(1.0)
        seen.append(_count(api))
    print(f"examples written after the client left: {seen[-1]} of 400")
    assert BATCH <= seen[-1] <= 3 * BATCH
