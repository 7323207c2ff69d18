"""HTTP load: /v1/execute and /v1/select under concurrent clients, against the sandbox pool alone.

    .venv/bin/python bench/load.py [--seconds 60] [--clients 50] [--workers 1]
    # the compose stack's shape: two API processes and two job workers on one PostgreSQL
    .venv/bin/python bench/load.py --postgres postgresql+psycopg://postgres@127.0.0.1:5432/postgres \
        --replicas 2 --job-workers 2 --jobs 8

In one run, on this machine:
  1. baseline: the sandbox pool itself (app.sandbox, the settings' workers, fed by 2 threads per
     warm parent) runs `ans = 12 * 5` for --pool-seconds: programs/s;
  2. the service: uvicorn on a loopback port (--workers server processes) over a fresh SQLite
     database with a small math pool, the LLM endpoint a closed port (no model runs; /v1/select's
     LLM features report their error and selection goes on without them);
  3. --clients concurrent httpx clients (async, one connection each) POST /v1/execute
     (`ans = 12 * 5`, checked) for --seconds, then /v1/select for --seconds. The client runs
     on the same cores as the server; `--client raw` swaps httpx for a minimal keep-alive
     HTTP/1.1 client to show how much of the machine httpx itself takes.
Prints requests/s, p50/p99 latency and errors for each route, and /v1/execute's throughput as a
ratio of the pool's programs/s (goal of issue 15: >= 0.60).

With --replicas N the service is N separate API processes (each its own port, as the compose
file's replicas behind its service name), client i talking to replica i mod N; --postgres makes
a throw-away database on that server (dropped at the end) instead of SQLite; --job-workers
starts that many `exemplar worker` processes on the same database, and --jobs submits that many
tabletop episodes (POST /v1/execute kind "tabletop", spread over the replicas) when the load
starts, then checks that every one succeeded on its first attempt.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

EXECUTE_BODY = {"kind": "python", "code": "ans = 12 * 5", "expected": 60}
SELECT_BODY = {"pool": "load", "question": "A shop sells 12 pens a day for 5 days. How many pens?"}


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q / 100 * (len(ordered) - 1))))] if ordered else 0.0


def tree_cpu_s(root: int, *, include_root: bool = True) -> float:
    """CPU seconds of `root` and its descendants, with the children they reaped."""
    parents: dict[int, list[int]] = {}
    stats: dict[int, list[str]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        stats[int(entry)] = fields
        parents.setdefault(int(fields[1]), []).append(int(entry))
    total, todo = 0, [root] if include_root else list(parents.get(root, []))
    while todo:
        pid = todo.pop()
        if pid not in stats:
            continue
        f = stats[pid]
        total += int(f[11]) + int(f[12]) + int(f[13]) + int(f[14])  # utime stime cutime cstime
        todo.extend(parents.get(pid, []))
    return total / os.sysconf("SC_CLK_TCK")


def own_cpu_s() -> float:
    t = os.times()
    return t.user + t.system


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def pool_programs_per_s(seconds: float) -> tuple[float, int, float]:
    """The sandbox pool's own rate on `ans = 12 * 5`, as the API builds it (app settings), and
    the CPU it used per program (its processes and the feeding threads)."""
    from app.config import Settings
    from app.sandbox.execution import make_math_sandbox

    settings = Settings()
    pool = make_math_sandbox(settings)
    done = [0]
    lock = threading.Lock()
    with pool:
        for _ in range(20):
            pool.run(EXECUTE_BODY["code"])
        deadline = time.perf_counter() + seconds

        def feed() -> None:
            n = 0
            while time.perf_counter() < deadline:
                result = pool.run(EXECUTE_BODY["code"])
                assert result.error is None and result.ans == 60, result
                n += 1
            with lock:
                done[0] += n

        threads = [threading.Thread(target=feed) for _ in range(2 * settings.sandbox.workers)]
        cpu0 = tree_cpu_s(os.getpid(), include_root=False) + own_cpu_s()
        t0 = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        elapsed = time.perf_counter() - t0
        cpu = tree_cpu_s(os.getpid(), include_root=False) + own_cpu_s() - cpu0
    return done[0] / elapsed, settings.sandbox.workers, cpu / max(1, done[0])


def service_env(url: str) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "HF_HUB_OFFLINE": "1",
            "EXEMPLAR_DATABASE_URL": url, "EXEMPLAR_LLM_BASE_URL": f"http://127.0.0.1:{free_port()}/v1",
            "EXEMPLAR_LLM_START": "lazy", "EXEMPLAR_LLM_RETRIES": "0", "EXEMPLAR_SANDBOX_PRESTART": "1"}


def fresh_postgres(admin_url: str) -> tuple[str, callable]:
    """(url of a new empty database on that server, drop())."""
    import uuid

    from sqlalchemy import text
    from sqlalchemy.engine import make_url

    from app.store.db import make_engine

    admin = make_engine(admin_url)
    name = f"exemplar_load_{uuid.uuid4().hex[:8]}"
    with admin.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))

    def drop() -> None:
        with admin.connect().execution_options(isolation_level="AUTOCOMMIT") as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()

    return make_url(admin_url).set(database=name).render_as_string(hide_password=False), drop


def start_job_workers(n: int, url: str, tmp: Path) -> list[subprocess.Popen]:
    env = {**service_env(url), "EXEMPLAR_WORKER_POLL_S": "0.2"}
    return [subprocess.Popen([sys.executable, "-m", "app.cli", "worker", "--log-level", "WARNING"],
                             cwd=ROOT, env=env, stdout=open(tmp / f"worker-{i}.log", "wb"),
                             stderr=subprocess.STDOUT) for i in range(n)]


def start_server(workers: int, tmp: Path, url: str | None = None,
                 name: str = "server") -> tuple[subprocess.Popen, str]:
    from app.store.migrate import upgrade

    if url is None:
        url = f"sqlite:///{tmp / 'load.db'}"
        upgrade(url)
    port = free_port()
    env = service_env(url)
    log = open(tmp / f"{name}.log", "wb")
    proc = subprocess.Popen(
        [sys.executable, "-m", "uvicorn", "--factory", "app.main:create_app", "--host", "127.0.0.1",
         "--port", str(port), "--workers", str(workers), "--log-level", "warning",
         "--no-access-log", "--timeout-keep-alive", "120"], cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise SystemExit(f"server exited:\n{(tmp / f'{name}.log').read_text()[-3000:]}")
        try:
            if httpx.get(f"{base}/readyz", timeout=2).status_code in (200, 503):
                return proc, base
        except httpx.HTTPError:
            pass
        time.sleep(0.3)
    proc.kill()
    raise SystemExit("server did not start")


def seed_pool(base: str) -> None:
    with httpx.Client(base_url=base, timeout=60) as c:
        r = c.post("/v1/pools", json={"name": "load", "domain": "math"})
        assert r.status_code == 201, r.text
        examples = [{"question": f"A farmer has {i + 3} cows and buys {i % 7 + 2} more. "
                                 f"Then {i % 3} run away. How many cows are there?",
                     "answer": f"cows = {i + 3}\nbought = {i % 7 + 2}\nans = cows + bought - {i % 3}"}
                    for i in range(40)]
        r = c.post("/v1/pools/load/examples", json={"examples": examples})
        assert r.status_code == 201, r.text


def submit_jobs(bases: list[str], n: int) -> list[str]:
    """POST n tabletop episodes (UA-UI tasks, hand-written programs) over the replicas."""
    from app.tabletop.tasks import UNSEEN_TEMPLATES, fill_program, make_task

    programs = ROOT / "tests" / "data" / "tabletop_programs"
    ids = []
    for i in range(n):
        template = UNSEEN_TEMPLATES[i % len(UNSEEN_TEMPLATES)]
        seed = i // len(UNSEEN_TEMPLATES)
        code = fill_program((programs / f"{template}.py").read_text(),
                            make_task(template, seed=seed, split="unseen"))
        r = httpx.post(f"{bases[i % len(bases)]}/v1/execute", timeout=60, json={
            "kind": "tabletop", "code": code,
            "task": {"template": template, "seed": seed, "split": "unseen"}})
        assert r.status_code == 202, r.text
        ids.append(r.json()["id"])
    return ids


def report_jobs(base: str, ids: list[str], timeout_s: float = 1800) -> None:
    deadline = time.monotonic() + timeout_s
    while True:
        jobs = [httpx.get(f"{base}/v1/jobs/{i}", timeout=30).json() for i in ids]
        if all(j["status"] in ("succeeded", "failed", "cancelled") for j in jobs):
            break
        if time.monotonic() > deadline:
            raise SystemExit("the tabletop jobs did not finish")
        time.sleep(1.0)
    ok = sum(1 for j in jobs if (j["result"] or {}).get("success"))
    twice = sum(1 for j in jobs if j["attempts"] != 1)
    workers = {a["worker_id"] for j in jobs for a in j.get("history", [])}
    print(f"tabletop jobs during the load: {ok}/{len(jobs)} succeeded, {twice} ran more than once, "
          f"{len(workers)} worker(s) took them")


class RawClient:
    """One keep-alive HTTP/1.1 connection that POSTs JSON: a load generator much cheaper than
    httpx (as wrk is), to show how much of the machine the client itself takes."""

    def __init__(self, base: str) -> None:
        host, port = base.removeprefix("http://").split(":")
        self.host, self.port = host, int(port)
        self.reader = self.writer = None

    async def post(self, path: str, json: dict) -> tuple[int, bytes]:
        import json as json_lib

        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
        payload = json_lib.dumps(json).encode()
        self.writer.write(b"POST %s HTTP/1.1\r\nHost: %s\r\nContent-Type: application/json\r\n"
                          b"Content-Length: %d\r\n\r\n%s" % (path.encode(), self.host.encode(),
                                                              len(payload), payload))
        head = await self.reader.readuntil(b"\r\n\r\n")
        status = int(head.split(b" ", 2)[1])
        length = 0
        for line in head.split(b"\r\n")[1:]:
            if line[:15].lower() == b"content-length:":
                length = int(line[15:])
        return status, await self.reader.readexactly(length)

    async def close(self) -> None:
        if self.writer is not None:
            self.writer.close()


async def drive_raw(base: str, path: str, body: dict, clients: int, seconds: float,
                    check, server_pid: int) -> dict:
    import json

    latencies: list[float] = []
    errors: dict[str, int] = {}
    conns = [RawClient(base) for _ in range(clients)]
    async def warm(conn: RawClient) -> None:
        for _ in range(2):
            await conn.post(path, body)

    await asyncio.gather(*(warm(c) for c in conns))
    deadline = time.perf_counter() + seconds

    async def one_client(conn: RawClient) -> None:
        while time.perf_counter() < deadline:
            t0 = time.perf_counter()
            try:
                status, data = await conn.post(path, body)
                key = None if status == 200 and check(json.loads(data)) else f"HTTP {status}"
            except (OSError, asyncio.IncompleteReadError) as exc:
                key, conn.writer = type(exc).__name__, None
            latencies.append(time.perf_counter() - t0)
            if key:
                errors[key] = errors.get(key, 0) + 1

    server_cpu0, client_cpu0 = tree_cpu_s(server_pid), own_cpu_s()
    t0 = time.perf_counter()
    await asyncio.gather(*(one_client(c) for c in conns))
    elapsed = time.perf_counter() - t0
    server_cpu, client_cpu = tree_cpu_s(server_pid) - server_cpu0, own_cpu_s() - client_cpu0
    for c in conns:
        await c.close()
    n = max(1, len(latencies))
    return {"requests": len(latencies), "rps": len(latencies) / elapsed,
            "server_cpu_ms": server_cpu / n * 1000, "client_cpu_ms": client_cpu / n * 1000,
            "p50_ms": percentile(latencies, 50) * 1000, "p99_ms": percentile(latencies, 99) * 1000,
            "errors": errors}


async def drive(bases: list[str], path: str, body: dict, clients: int, seconds: float,
                check, server_pids: list[int]) -> dict:
    """`clients` concurrent clients, client i on bases[i % len(bases)]."""
    from contextlib import AsyncExitStack

    latencies: list[float] = []
    errors: dict[str, int] = {}
    per_base = -(-clients // len(bases))
    limits = httpx.Limits(max_connections=per_base, max_keepalive_connections=per_base)
    async with AsyncExitStack() as stack:
        pool = [await stack.enter_async_context(httpx.AsyncClient(base_url=b, limits=limits, timeout=30))
                for b in bases]
        # Warm every server process (and its sandbox pool) before the clock starts.
        await asyncio.gather(*(pool[i % len(pool)].post(path, json=body) for i in range(clients * 2)))
        deadline = time.perf_counter() + seconds

        async def one_client(client: httpx.AsyncClient) -> None:
            while time.perf_counter() < deadline:
                t0 = time.perf_counter()
                try:
                    r = await client.post(path, json=body)
                    ok = r.status_code == 200 and check(r.json())
                    key = None if ok else f"HTTP {r.status_code}"
                except httpx.HTTPError as exc:
                    key = type(exc).__name__
                latencies.append(time.perf_counter() - t0)
                if key:
                    errors[key] = errors.get(key, 0) + 1

        server_cpu0, client_cpu0 = sum(map(tree_cpu_s, server_pids)), own_cpu_s()
        t0 = time.perf_counter()
        await asyncio.gather(*(one_client(pool[i % len(pool)]) for i in range(clients)))
        elapsed = time.perf_counter() - t0
        server_cpu = sum(map(tree_cpu_s, server_pids)) - server_cpu0
        client_cpu = own_cpu_s() - client_cpu0
    n = max(1, len(latencies))
    return {"requests": len(latencies), "rps": len(latencies) / elapsed,
            "server_cpu_ms": server_cpu / n * 1000, "client_cpu_ms": client_cpu / n * 1000,
            "p50_ms": percentile(latencies, 50) * 1000, "p99_ms": percentile(latencies, 99) * 1000,
            "errors": errors}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="per route")
    parser.add_argument("--clients", type=int, default=50)
    parser.add_argument("--workers", type=int, default=1, help="uvicorn server processes")
    parser.add_argument("--replicas", type=int, default=1,
                        help="separate API processes (each --workers uvicorn processes)")
    parser.add_argument("--postgres", default=None, metavar="ADMIN_URL",
                        help="run on a throw-away database of this PostgreSQL server")
    parser.add_argument("--job-workers", type=int, default=0, help="`exemplar worker` processes")
    parser.add_argument("--jobs", type=int, default=0,
                        help="tabletop episodes submitted when the load starts (needs --job-workers)")
    parser.add_argument("--pool-seconds", type=float, default=None,
                        help="baseline duration (default: --seconds / 3, at least 5)")
    parser.add_argument("--routes", default="execute,select")
    parser.add_argument("--client", choices=["httpx", "raw"], default="httpx",
                        help="httpx.AsyncClient, or a minimal keep-alive HTTP/1.1 client (cheaper)")
    args = parser.parse_args()

    pool_rate, pool_workers, pool_cpu = pool_programs_per_s(
        args.pool_seconds or max(5.0, args.seconds / 3))
    print(f"sandbox pool alone: {pool_rate:,.0f} programs/s ({pool_workers} warm parents), "
          f"{pool_cpu * 1000:.2f} ms CPU per program; load average {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores")

    if args.jobs and not args.job_workers:
        parser.error("--jobs needs --job-workers")
    if args.client == "raw" and args.replicas > 1:
        parser.error("--client raw talks to one replica")
    drop = None
    with tempfile.TemporaryDirectory(prefix="exemplar-load-") as tmp:
        url = None
        if args.postgres:
            from app.store.migrate import upgrade

            url, drop = fresh_postgres(args.postgres)
            upgrade(url)
        servers = [start_server(args.workers, Path(tmp), url, name=f"server-{i}")
                   for i in range(args.replicas)]
        procs = [p for p, _ in servers]
        bases = [b for _, b in servers]
        base = bases[0]
        job_workers = start_job_workers(args.job_workers, url or f"sqlite:///{Path(tmp) / 'load.db'}",
                                        Path(tmp)) if args.job_workers else []
        proc = procs[0]
        print(f"service: {args.replicas} API process(es) x {args.workers} uvicorn worker(s), "
              f"{args.job_workers} job worker(s), database "
              f"{'PostgreSQL' if url else 'SQLite'}")
        try:
            seed_pool(base)
            job_ids = submit_jobs(bases, args.jobs)
            results = {}
            routes = {"execute": ("/v1/execute", EXECUTE_BODY,
                                  lambda b: b.get("ans") == 60 and b.get("correct") is True),
                      "select": ("/v1/select", SELECT_BODY, lambda b: len(b.get("examples", [])) > 0)}
            for name in args.routes.split(","):
                path, body, check = routes[name]
                if args.client == "httpx":
                    r = asyncio.run(drive(bases, path, body, args.clients, args.seconds, check,
                                          [p.pid for p in procs]))
                else:
                    r = asyncio.run(drive_raw(base, path, body, args.clients, args.seconds, check,
                                              proc.pid))
                results[name] = r
                errs = sum(r["errors"].values())
                print(f"POST {path:12s} {args.clients} clients, {args.seconds:g} s, "
                      f"{args.replicas} x {args.workers} server process(es), {args.client} client: "
                      f"{r['rps']:,.0f} req/s, "
                      f"p50 {r['p50_ms']:.1f} ms, p99 {r['p99_ms']:.1f} ms, "
                      f"errors {errs}{' ' + str(r['errors']) if errs else ''} "
                      f"({r['requests']:,} requests); CPU per request: server "
                      f"{r['server_cpu_ms']:.2f} ms (sandbox included), client "
                      f"{r['client_cpu_ms']:.2f} ms")
            if job_ids:
                report_jobs(base, job_ids)
        finally:
            for p in procs + job_workers:
                p.terminate()
            for p in procs + job_workers:
                try:
                    p.wait(timeout=30)
                except subprocess.TimeoutExpired:
                    p.kill()
            if drop is not None:
                drop()
    if "execute" in results:
        ratio = results["execute"]["rps"] / pool_rate
        print(f"/v1/execute over HTTP / sandbox pool alone: {ratio:.2f} (goal >= 0.60); "
              f"HTTP layer CPU per request (server, beyond the pool's): "
              f"{results['execute']['server_cpu_ms'] - pool_cpu * 1000:.2f} ms")


if __name__ == "__main__":
    main()
