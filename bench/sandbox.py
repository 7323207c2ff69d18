"""Sandbox speed: programs/s and per-program overhead against in-process ``exec``.

    .venv/bin/python bench/sandbox.py [--programs 2000] [--workers 2] [--isolation auto]

Runs the same small PoT-style programs three ways in one process:
  1. baseline: ``exec`` in this process (no isolation at all), timing each program;
  2. latency: one at a time through the sandbox pool; overhead = latency - baseline time;
  3. throughput: ``--workers`` threads feeding the pool's ``--workers`` warm parents.
Goal (issue 4): >= 800 programs/s on 2 cores, p50 overhead <= 2 ms, with full isolation.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from app.core.answers import floatify_ans  # noqa: E402
from app.sandbox import Sandbox, math_sandbox  # noqa: E402


def make_programs(n: int) -> list[str]:
    """Small programs of the kind PoT writes: a few assignments, sometimes math, a loop."""
    programs = []
    for i in range(n):
        kind = i % 4
        if kind == 0:
            programs.append(f"eggs = {i % 50 + 10}\neaten = 3\nans = (eggs - eaten) * 2")
        elif kind == 1:
            programs.append(f"import math\nside = {i % 9 + 1}\nans = math.sqrt(side ** 2 + 9)")
        elif kind == 2:
            programs.append(f"total = 0\nfor k in range({i % 20 + 5}):\n    total += k * 1.5\n"
                            f"ans = total")
        else:
            programs.append(f"price = {i % 30 + 1}\ndiscount = 0.25\n"
                            f"print('price', price)\nans = round(price * (1 - discount), 2)")
    return programs


def baseline(programs: list[str]) -> list[float]:
    """Seconds per program with plain in-process compile + exec (no isolation)."""
    import math  # noqa: F401 - imported once, as the warm parent does

    times = []
    for code in programs:
        t0 = time.perf_counter()
        scope: dict = {}
        exec(compile(code, "<program>", "exec"), scope)
        floatify_ans(scope.get("ans"))
        times.append(time.perf_counter() - t0)
    return times


def _tree_cpu_s(root: int) -> float:
    """CPU seconds used by ``root``'s descendants, counting the children they reaped."""
    from load import tree_cpu_s  # bench/load.py: one /proc walk for both benches

    return tree_cpu_s(root, include_root=False)


def _self_cpu_s() -> float:
    t = os.times()
    return t.user + t.system


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(round(q / 100 * (len(ordered) - 1))))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--programs", type=int, default=2000)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    parser.add_argument("--profile", default="",
                        help="one profile (module:NAME); default: the routed math sandbox that "
                             "POST /v1/execute uses")
    parser.add_argument("--isolation", default="auto", choices=["auto", "bubblewrap", "process"])
    args = parser.parse_args()
    programs = make_programs(args.programs)

    pool = (Sandbox(args.profile, workers=args.workers, isolation_mode=args.isolation)
            if args.profile else math_sandbox(workers=args.workers, isolation_mode=args.isolation))
    with pool:
        status = pool.status()
        import contextlib
        import io

        for code in programs[:50]:  # warm up both paths
            pool.run(code)
        with contextlib.redirect_stdout(io.StringIO()):  # the sandbox captures stdout too
            base = baseline(programs)
            base = baseline(programs)

        latencies = []
        for code in programs:
            t0 = time.perf_counter()
            result = pool.run(code)
            latencies.append(time.perf_counter() - t0)
            if result.error is not None:
                raise SystemExit(f"benchmark program failed: {result.error}\n{code}")
        overheads = [lat - b for lat, b in zip(latencies, base)]

        queue = list(programs)
        lock = threading.Lock()

        def feed() -> None:
            while True:
                with lock:
                    if not queue:
                        return
                    code = queue.pop()
                pool.run(code)

        threads = [threading.Thread(target=feed) for _ in range(args.workers)]
        host_cpu0, tree_cpu0 = _self_cpu_s(), _tree_cpu_s(os.getpid())
        t0 = time.perf_counter()
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        elapsed = time.perf_counter() - t0
        host_cpu = _self_cpu_s() - host_cpu0
        tree_cpu = _tree_cpu_s(os.getpid()) - tree_cpu0

    base_rate = len(programs) / sum(base)
    rate = len(programs) / elapsed
    ms = 1000.0
    print(f"isolation: {status['level']} (bubblewrap={status['bubblewrap']}, "
          f"seccomp={status['seccomp']}, namespaces={','.join(status['namespaces']) or '-'})")
    print(f"programs: {len(programs)}  workers: {args.workers}  cores: {os.cpu_count()}")
    print(f"baseline in-process exec: {base_rate:,.0f} programs/s, "
          f"p50 {statistics.median(base) * ms:.3f} ms")
    print(f"sandbox latency (one at a time): p50 {statistics.median(latencies) * ms:.3f} ms, "
          f"p99 {percentile(latencies, 99) * ms:.3f} ms")
    print(f"sandbox overhead vs exec: p50 {statistics.median(overheads) * ms:.3f} ms, "
          f"p99 {percentile(overheads, 99) * ms:.3f} ms  (goal: p50 <= 2 ms)")
    cpu_ms = (host_cpu + tree_cpu) / len(programs) * ms
    cores = os.cpu_count() or 1
    print(f"cpu per program: {cpu_ms:.3f} ms (host {host_cpu / len(programs) * ms:.3f}, sandbox "
          f"{tree_cpu / len(programs) * ms:.3f}); cpu-bound capacity on {cores} cores: "
          f"{cores / cpu_ms * ms:,.0f} programs/s; load average now "
          f"{os.getloadavg()[0]:.1f}")
    print(f"sandbox throughput: {rate:,.0f} programs/s with {args.workers} threads "
          f"(goal: >= 800), {rate / base_rate:.3f}x the in-process baseline")


if __name__ == "__main__":
    main()
