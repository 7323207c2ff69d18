"""Event-loop stalls: what a body can make the server do is bounded before it is parsed, and
large bodies are parsed and validated off the event loop, so /healthz stays responsive beside
hostile requests (uvicorn subprocess on loopback, real SQLite)."""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import httpx
import psutil
import pytest
from fastapi.routing import APIRoute

from app.api.bodies import BoundedJSONRoute
from app.store.migrate import upgrade
from tests.integration.api.security.attack import error, exemplar_serve, raw_json

# The body of the report: 500,000 empty objects (1.5 MB), once 12.8 s of the event loop.
HOSTILE = b'{"examples": [' + b",".join([b"{}"] * 500_000) + b"]}"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    url = f"sqlite:///{tmp_path_factory.mktemp('bodies') / 'exemplar.db'}"
    upgrade(url)
    with exemplar_serve(url) as running:
        with httpx.Client(base_url=running.base_url, timeout=60) as client:
            assert client.post("/v1/pools", json={"name": "P", "domain": "math"}).status_code == 201
        yield running


_PROBE = """
import sys, time, json, httpx
latencies = []
with httpx.Client(base_url=sys.argv[1], timeout=60) as client:
    print("ready", flush=True)
    while not sys.stdin.closed:
        started = time.perf_counter()
        assert client.get("/healthz").status_code == 200
        latencies.append(time.perf_counter() - started)
        time.sleep(0.005)
        if os.path.exists(sys.argv[2]):
            break
print(json.dumps(latencies), flush=True)
"""


class HealthProbe:
    """Polls /healthz from its own process (no GIL shared with the attacking threads) while
    the block runs; keeps every latency."""

    def __init__(self, base_url: str, tmp_path) -> None:
        self.base_url = base_url
        self.stop_file = tmp_path / "stop-probe"
        self.latencies: list[float] = []

    def __enter__(self) -> HealthProbe:
        self.proc = subprocess.Popen([sys.executable, "-c", "import os\n" + _PROBE,
                                      self.base_url, str(self.stop_file)],
                                     stdout=subprocess.PIPE, stdin=subprocess.PIPE, text=True)
        assert self.proc.stdout.readline().strip() == "ready"
        time.sleep(0.3)  # a few answers before the attack
        return self

    def __exit__(self, *exc) -> None:
        time.sleep(0.1)
        self.stop_file.write_text("stop")
        out, _ = self.proc.communicate(timeout=60)
        self.stop_file.unlink()
        self.latencies = json.loads(out.strip().splitlines()[-1])


def _cpu_s(pid: int) -> float:
    times = psutil.Process(pid).cpu_times()
    return times.user + times.system + times.children_user + times.children_system


def _fire(base_url: str, body: bytes, times: int, concurrency: int) -> list[httpx.Response]:
    def one(_: int) -> httpx.Response:
        with httpx.Client(base_url=base_url, timeout=120) as client:
            return raw_json(client, "POST", "/v1/pools/P/examples", body)

    with ThreadPoolExecutor(concurrency) as pool:
        return list(pool.map(one, range(times)))


def test_hostile_body_of_empty_objects_is_413_and_healthz_stays_responsive(server, tmp_path):
    cpu_before = _cpu_s(server.pid)
    with HealthProbe(server.base_url, tmp_path) as probe:
        answers = _fire(server.base_url, HOSTILE, times=12, concurrency=4)
    cpu_s = _cpu_s(server.pid) - cpu_before
    for answer in answers:
        assert "EXEMPLAR_MAX_JSON_VALUES" in error(answer, 413)
    _report("12 hostile 1.5 MB bodies", probe.latencies, cpu_s)
    # The work a hostile body can cause is bounded (it was 12.8 s of CPU, all on the event
    # loop): CPU time of the server, /healthz's answers included, does not depend on the load
    # of the machine the way wall-clock latencies do.
    assert cpu_s / len(answers) < 0.1, f"{cpu_s / len(answers) * 1e3:.0f} ms of CPU per body"
    _assert_responsive(probe.latencies)


def test_large_invalid_body_is_validated_off_the_loop(server, tmp_path):
    # 1,000 examples (the batch limit), each with a wrong type: 1.2 MB. Validated in a thread,
    # and only up to the first bad example (it took 1,000 errors before).
    body = json.dumps({"examples": [{"question": "q" * 1000, "answer": 5}] * 1000}).encode()
    cpu_before = _cpu_s(server.pid)
    with HealthProbe(server.base_url, tmp_path) as probe:
        answers = _fire(server.base_url, body, times=8, concurrency=4)
    cpu_s = _cpu_s(server.pid) - cpu_before
    for answer in answers:
        detail = error(answer, 422)
        assert "examples.0.answer" in detail
        assert [e["field"] for e in answer.json()["errors"]] == ["examples.0.answer"]
    _report("8 invalid 1.2 MB bodies", probe.latencies, cpu_s)
    _assert_responsive(probe.latencies)


def _report(what: str, latencies: list[float], cpu_s: float) -> None:
    print(f"/healthz beside {what}: {len(latencies)} answers, median "
          f"{statistics.median(latencies) * 1e3:.1f} ms, worst {max(latencies) * 1e3:.1f} ms; "
          f"server CPU {cpu_s * 1e3:.0f} ms")


def _assert_responsive(latencies: list[float]) -> None:
    """/healthz kept answering beside the attack. Its latencies are wall-clock on a shared
    machine, so the bound is on the typical answer (100 ms, the issue's bound) and, for the
    worst, on a stall of the kind the attack caused (seconds), not on scheduler noise."""
    assert len(latencies) >= 10
    assert statistics.median(latencies) < 0.1
    assert max(latencies) < 1.0, f"/healthz stalled {max(latencies) * 1e3:.0f} ms"


@pytest.mark.parametrize("body, status, needle", [
    (b"[" * 1000, 413, "EXEMPLAR_MAX_JSON_DEPTH"),
    (b"[" * 100_000, 413, "EXEMPLAR_MAX_JSON_VALUES"),
    (b'{"examples": [' + b",".join([b"1"] * 60_000) + b"]}", 413, "EXEMPLAR_MAX_JSON_VALUES"),
    (b'{"examples": [' + b",".join([b"[]"] * 60_000) + b"]}", 413, "EXEMPLAR_MAX_JSON_VALUES"),
    # A string whose escaped quotes never end: each quote is looked at once.
    (b'{"examples": "' + b'\\"' * 500_000, 400, "unterminated string"),
    (b'{"examples": [' + b"9" * 5000 + b"]}", 422, "digits"),
    (b'{"examples": [{"question": "q", "answer": "a", "metadata": {"x": -Infinity}}]}', 422,
     "Infinity"),
])
def test_bounded_before_parsing(server, body, status, needle):
    with httpx.Client(base_url=server.base_url, timeout=60) as client:
        assert needle in error(raw_json(client, "POST", "/v1/pools/P/examples", body), status)
        assert client.get("/v1/pools/P/examples").status_code == 200


def test_each_route_class_has_its_own_byte_limit(server):
    with httpx.Client(base_url=server.base_url, timeout=60) as client:
        # A JSON body over EXEMPLAR_MAX_BODY_BYTES (2 MiB) is refused before it is read...
        big = b'{"code": "' + b"x" * (3 * 1024 * 1024) + b'"}'
        assert "EXEMPLAR_MAX_BODY_BYTES" in error(raw_json(client, "POST", "/v1/execute", big), 413)
        # ...while an import of the same size is under its own, larger limit.
        lines = b"".join(json.dumps({"question": f"q{i}" + "x" * 32_000, "answer": "ans = 1"})
                         .encode() + b"\n" for i in range(100))
        assert len(lines) > 3 * 1024 * 1024
        r = client.post("/v1/pools/P/import", content=lines,
                        headers={"content-type": "application/x-ndjson"})
        assert r.status_code == 200, r.text[:300]
        assert r.json()["records"] == 100


def test_every_json_route_is_bounded(app):
    """A router added without `route_class=BoundedJSONRoute` would parse its bodies unbounded."""
    unbounded = [f"{sorted(r.methods)} {r.path}" for r in _api_routes(app)
                 if r.body_field is not None and not isinstance(r, BoundedJSONRoute)
                 and r.path.startswith("/v1")]
    assert unbounded == []


def _api_routes(app):
    for route in app.router.routes:
        original = getattr(route, "original_router", None)
        if original is not None:
            yield from (r for r in original.routes if isinstance(r, APIRoute))
        elif isinstance(route, APIRoute):
            yield route


def test_large_valid_bodies_go_through_the_thread_and_are_stored(server):
    """Bodies from EXEMPLAR_JSON_THREAD_BYTES (64 KiB) on are validated in a thread and handed
    to the route as the validated model: they must work as small ones do."""
    examples = [{"question": f"How many apples does Tom have after buying {i}? " + "x" * 300,
                 "answer": f"ans = 3 + {i}", "metadata": {"n": i, "tags": ["a", "b"]}}
                for i in range(300)]
    body = json.dumps({"examples": examples}).encode()
    assert len(body) > 64 * 1024
    with httpx.Client(base_url=server.base_url, timeout=120) as client:
        r = raw_json(client, "POST", "/v1/pools/P/examples", body)
        assert r.status_code == 201, r.text[:300]
        assert len(r.json()["created"]) == 300
        assert r.json()["created"][7]["metadata"] == {"n": 7, "tags": ["a", "b"]}
        code = "# " + "y" * 80_000 + "\nans = 6 * 7"
        r = client.post("/v1/execute", json={"code": code})
        assert r.status_code == 200 and r.json()["ans"] == 42, r.text[:300]
        r = client.post("/v1/execute", json={"kind": "python", "code": code, "use_abs": 0})
        assert error(r, 422)
