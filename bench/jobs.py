"""Job queue and worker throughput: what the queue costs per job, and the speed-up of N
`exemplar worker` processes over one on tabletop episodes (sandboxed, renders included).

    .venv/bin/python bench/jobs.py                        # 120 UA-UI trials on 1, 2 and 4 workers
    .venv/bin/python bench/jobs.py --workers 2 --episodes 40
    .venv/bin/python bench/jobs.py --database-url postgresql+psycopg://postgres@127.0.0.1/test

Each figure is a ratio against a baseline measured in the same run:
- queue: enqueue + claim + complete of no-op jobs in one process, against one plain INSERT each;
- workers: wall time of the same tabletop jobs on 1 worker over that on N workers, and that
  no job ran twice (each finished on its first and only attempt, by one worker).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != ROOT / "bench"]
sys.path.insert(0, str(ROOT))

import argparse  # noqa: E402
import os  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import uuid  # noqa: E402

from sqlalchemy import delete, insert  # noqa: E402

from app.core.clock import utcnow  # noqa: E402
from app.jobs.queue import JobQueue  # noqa: E402
from app.jobs.states import TERMINAL_STATES  # noqa: E402
from app.store.db import make_engine  # noqa: E402
from app.store.migrate import upgrade  # noqa: E402
from app.store.models import Job  # noqa: E402
from app.tabletop.tasks import UNSEEN_TEMPLATES, fill_program, make_task  # noqa: E402

PROGRAMS = ROOT / "tests" / "data" / "tabletop_programs"


def bench_queue(queue: JobQueue, n: int) -> tuple[float, float]:
    """Seconds per job for a full queue round trip, and for a bare INSERT of a job row."""
    started = time.perf_counter()
    for _ in range(n):
        with queue.engine.begin() as conn:
            conn.execute(insert(Job.__table__).values(
                id=str(uuid.uuid4()), kind="bench-insert", payload={}, status="succeeded",
                progress={}, attempts=0, max_attempts=1, cancel_requested=False,
                created_at=utcnow()))
    insert_s = (time.perf_counter() - started) / n
    started = time.perf_counter()
    for _ in range(n):
        queue.enqueue("bench-noop", {})
        lease = queue.claim("bench", lease_s=30, kinds=["bench-noop"])
        queue.complete(lease, {"ok": True})
    round_trip_s = (time.perf_counter() - started) / n
    with queue.engine.begin() as conn:
        conn.execute(delete(Job.__table__).where(Job.kind.in_(["bench-insert", "bench-noop"])))
    return round_trip_s, insert_s


def tabletop_payloads(n: int) -> list[dict]:
    payloads = []
    for i in range(n):
        template = UNSEEN_TEMPLATES[i % len(UNSEEN_TEMPLATES)]
        task = make_task(template, seed=i // len(UNSEEN_TEMPLATES), split="unseen")
        code = fill_program((PROGRAMS / f"{template}.py").read_text(), task)
        spec = {"template": template, "seed": i // len(UNSEEN_TEMPLATES), "split": "unseen"}
        payloads.append({"code": code, "task": spec, "timeout_s": 60, "max_actions": 200})
    return payloads


def run_workers(queue: JobQueue, url: str, payloads: list[dict], workers: int) -> tuple[float, int, int, int]:
    """Wall time for `workers` worker processes to finish `payloads`, how many succeeded, how
    many ran more than once (attempts > 1), and how many workers took part."""
    env = dict(os.environ, EXEMPLAR_DATABASE_URL=url, EXEMPLAR_WORKER_POLL_S="0.05",
               EXEMPLAR_WORKER_CONCURRENCY="1", EXEMPLAR_LLM_START="lazy")
    procs = [subprocess.Popen([sys.executable, "-m", "app.cli", "worker", "--log-level", "WARNING"],
                              cwd=ROOT, env=env) for _ in range(workers)]
    try:
        # Warm-up: every worker starts its sandbox (the scene is built there) before timing.
        warm = [queue.enqueue("tabletop", payloads[0]) for _ in range(workers)]
        _wait(queue, warm)
        started = time.perf_counter()
        ids = [queue.enqueue("tabletop", p) for p in payloads]
        done = _wait(queue, ids)
        wall = time.perf_counter() - started
    finally:
        for proc in procs:
            proc.send_signal(signal.SIGTERM)
        for proc in procs:
            proc.wait(60)
    ok = sum(1 for job in done if (job["result"] or {}).get("success"))
    twice = sum(1 for job in done if job["attempts"] != 1)
    return wall, ok, twice, len({job["worker_id"] for job in done})


def _wait(queue: JobQueue, ids: list[str], timeout_s: float = 3600) -> list[dict]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        jobs = [queue.get(i) for i in ids]
        if all(j["status"] in TERMINAL_STATES for j in jobs):
            return jobs
        time.sleep(0.2)
    raise TimeoutError("jobs did not finish")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--database-url", default=None, help="default: SQLite in a temp dir")
    parser.add_argument("--workers", default="2,4", help="comma-separated worker counts to "
                        "compare with one worker")
    parser.add_argument("--episodes", type=int, default=120, help="UA-UI tabletop jobs")
    parser.add_argument("--queue-jobs", type=int, default=200)
    args = parser.parse_args()

    tmp = tempfile.TemporaryDirectory()
    url = args.database_url or f"sqlite:///{Path(tmp.name) / 'bench.db'}"
    upgrade(url)
    engine = make_engine(url)
    queue = JobQueue(engine)
    print(f"database: {engine.dialect.name}")

    round_trip, bare = bench_queue(queue, args.queue_jobs)
    print(f"queue: enqueue+claim+complete {round_trip * 1000:.2f} ms a job, "
          f"{round_trip / bare:.1f}x one plain INSERT ({bare * 1000:.2f} ms)")

    if args.episodes > 0:
        payloads = tabletop_payloads(args.episodes)
        wall_1, ok_1, twice_1, _ = run_workers(queue, url, payloads, 1)
        print(f"tabletop: {args.episodes} UA-UI episodes on 1 worker: {wall_1:.1f} s "
              f"({ok_1}/{args.episodes} succeeded, {twice_1} ran twice)")
        for n in [int(w) for w in args.workers.split(",") if w.strip() and int(w) > 1]:
            wall_n, ok_n, twice_n, used = run_workers(queue, url, payloads, n)
            print(f"tabletop: on {n} workers ({used} took jobs): {wall_n:.1f} s "
                  f"({ok_n}/{args.episodes} succeeded, {twice_n} ran twice), speed-up "
                  f"{wall_1 / wall_n:.2f}x over one worker (cores: {os.cpu_count()})")
    engine.dispose()
    tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
