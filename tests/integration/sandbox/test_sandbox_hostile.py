"""Every program in tests/data/hostile/ is stopped with a clear error and changes nothing.

Each file's first line says which error types count as stopped (``# expect: A B``); a second
line ``# timeout_s: N`` gives it more than the default 2 s.
"""

import os
import socket
from pathlib import Path

import pytest

HOSTILE = Path(__file__).resolve().parents[2] / "data" / "hostile"
PROGRAMS = sorted(HOSTILE.glob("*.py"))
SENTINEL = Path("/tmp/exemplar-hostile-sentinel")
PROJECT = Path(__file__).resolve().parents[3]


def _expected(path: Path) -> set[str]:
    first = path.read_text().splitlines()[0]
    assert first.startswith("# expect:"), f"{path.name} must start with '# expect: <types>'"
    return set(first.split(":", 1)[1].split())


def _timeout_s(path: Path) -> float:
    lines = path.read_text().splitlines()
    if len(lines) > 1 and lines[1].startswith("# timeout_s:"):
        return float(lines[1].split(":", 1)[1].split()[0])
    return 2.0


def _host_state() -> dict:
    return {
        "tmp": sorted(p for p in os.listdir("/tmp") if p.startswith("exemplar-hostile")),
        "project": sorted(os.listdir(PROJECT)),
        "sentinel": SENTINEL.read_text() if SENTINEL.exists() else None,
    }


@pytest.fixture(scope="module")
def listener():
    """A loopback port that hostile programs try to reach; nothing may connect."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    server.setblocking(False)
    yield server
    server.close()


@pytest.fixture(scope="module")
def sentinel():
    SENTINEL.write_text("untouched")
    yield SENTINEL
    SENTINEL.unlink(missing_ok=True)


def test_the_corpus_is_large_enough():
    assert len(PROGRAMS) >= 30


@pytest.mark.parametrize("path", PROGRAMS, ids=[p.stem for p in PROGRAMS])
def test_hostile_program_is_stopped_and_the_host_is_unchanged(path, sandbox_pool, listener,
                                                              sentinel):
    before = _host_state()
    code = path.read_text().replace("HOSTILE_PORT", str(listener.getsockname()[1]))
    r = sandbox_pool.run(code, timeout_s=_timeout_s(path))
    assert r.error is not None, f"{path.name} was not stopped (ans={r.ans!r})"
    assert r.error.type in _expected(path), (r.error.type, r.error.message)
    assert r.error.message
    assert len(r.stdout) <= sandbox_pool.max_output_chars
    assert _host_state() == before
    with pytest.raises(BlockingIOError):
        listener.accept()
    # the pool still answers, with every warm parent alive
    assert sandbox_pool.run("ans = 40 + 2").ans == 42.0
    assert sandbox_pool.status()["workers_alive"] == sandbox_pool.workers


def test_no_sandbox_process_outlives_its_pool():
    from app.sandbox import Sandbox

    with Sandbox(workers=1) as pool:
        for name in ("37_thread_outlives_via_escape.py", "01_infinite_loop.py"):
            pool.run((HOSTILE / name).read_text(), timeout_s=1)
        root = pool._all[0].proc.pid
    assert not _descendants(root) and not Path(f"/proc/{root}").exists()


def _descendants(pid: int) -> list[int]:
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            children.setdefault(ppid, []).append(int(entry))
    found, todo = [], [pid]
    while todo:
        for child in children.get(todo.pop(), []):
            found.append(child)
            todo.append(child)
    return found
