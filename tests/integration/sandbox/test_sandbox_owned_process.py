"""The sandbox holds when a program owns its process (tests/integration/sandbox/owned_process.py
switches the Python guards off first): the OS boundary alone must stop each attack.

One warm parent, so that every run follows the attacker's in the same sandbox, as the next
client's program would.
"""

from __future__ import annotations

import json
import time
import uuid

import owned_process as attacks
import pytest

from app.sandbox import Sandbox, isolation

pytestmark = pytest.mark.skipif(isolation.bubblewrap_works() is None,
                                reason="the OS boundary under test is bubblewrap's")


@pytest.fixture(scope="module")
def pool():
    with Sandbox(workers=1, timeout_s=5.0, memory_mb=512, max_output_chars=65_536) as p:
        yield p


def _warm_pid(pool: Sandbox) -> int:
    (proc,) = pool._all
    return proc.proc.pid


def _collect(pool: Sandbox) -> dict:
    result = pool.run(attacks.COLLECT, timeout_s=20)
    assert result.error is None, result.error
    return json.loads(result.ans)


def test_the_escape_really_switches_the_guards_off(pool):
    # a positive control: after ESCAPE, what the guards refuse (reading /proc) works, and the
    # memory scanner finds a secret where there is one (its own)
    secret = f"SECRET-{uuid.uuid4().hex}"
    code = attacks.ESCAPE + (f"mine = '{secret}'\n"
                             "ans = json.dumps([read_memory('self', SECRET), len(visible_pids())])")
    result = pool.run(code, timeout_s=20)
    assert result.error is None, result.error
    found, pids = json.loads(result.ans)
    assert found == "found" and pids >= 1
    guarded = pool.run("import os\nans = os.listdir('/proc')")
    assert guarded.error is not None  # without the escape the guards hold


def test_a_forged_result_ends_the_run_and_nothing_of_it_lives_on(pool):
    started = time.monotonic()
    forged = pool.run(attacks.FORGE_AND_LINGER, timeout_s=5)
    assert forged.ans == "forged early" and time.monotonic() - started < 4
    secret = f"SECRET-{uuid.uuid4().hex}"
    victim = pool.run(attacks.victim(secret), timeout_s=20)
    assert victim.error is None and victim.ans == float(len(secret) * 3)
    seen = _collect(pool)
    python_runs = {pid: s for pid, s in seen["seen"].items() if "app.sandbox" not in s["cmd"]
                   and "python" in s["cmd"]}
    assert python_runs == {}, f"a process of an earlier run is still alive: {python_runs}"
    for pid, info in seen["seen"].items():
        assert info["secret"] != "found" and info["loot"] != "found", (pid, info)
    assert seen["own_secret"] == "absent"  # nothing of an earlier client in a fresh run's memory


def test_no_run_can_read_the_warm_parent(pool):
    seen = _collect(pool)
    (proc,) = pool._all
    warm = seen["seen"][str(proc.ready["pid"])]
    assert warm["secret"].startswith("denied"), warm
    # what else it sees is bubblewrap's init (PID 1 of the sandbox), which holds no client data
    assert set(seen["seen"]) <= {"1", str(proc.ready["pid"])}, seen


def test_a_sleeping_run_is_killed_at_its_wall_clock_limit(pool):
    started = time.monotonic()
    result = pool.run(attacks.ESCAPE + "real_import('time').sleep(3600)", timeout_s=1)
    assert result.error is not None and result.error.type == "Timeout"
    assert time.monotonic() - started < 5
    forged = pool.run(attacks.FORGE_AND_SLEEP, timeout_s=5)
    assert forged.ans == 1.0
    seen = _collect(pool)
    assert not [s for s in seen["seen"].values() if "app.sandbox" not in s["cmd"]
                and "python" in s["cmd"]]


def test_sysv_ipc_is_refused(pool):
    result = pool.run(attacks.SYSV_SHM, timeout_s=10)
    assert result.error is None, result.error
    out = json.loads(result.ans)
    assert all(shm_id == -1 for shm_id, _ in out["shm"]), out
    assert out["sem"] == -1 and out["msg"] == -1


def test_a_run_cannot_kill_or_signal_the_warm_parent(pool):
    before = _warm_pid(pool)
    result = pool.run(attacks.KILL_PARENT, timeout_s=10)
    assert result.error is None, result.error
    outcomes = json.loads(result.ans)
    assert not [k for k, v in outcomes.items() if k.startswith("setown") and v == "allowed"]
    after = pool.run("ans = 6 * 7")
    assert after.ans == 42.0 and after.error is None
    assert _warm_pid(pool) == before  # the same warm parent: it was not killed and replaced


def test_a_deeply_nested_result_frame_is_a_bad_result_not_a_dead_parent(pool):
    before = _warm_pid(pool)
    result = pool.run(attacks.DEEP_FRAME, timeout_s=10)
    assert result.error is not None and result.error.type == "SandboxError"
    assert "bad result" in result.error.message
    assert pool.run("ans = 1 + 1").ans == 2.0
    assert _warm_pid(pool) == before


def test_the_output_cap_is_the_hosts(pool):
    result = pool.run(attacks.huge_stdout(1_000_000), timeout_s=10)
    assert result.error is not None and result.error.type == "OutputLimitExceeded"
    assert len(result.stdout) == 65_536 and result.ans is None
    flood = pool.run(attacks.huge_stdout(8_400_000), timeout_s=20)
    assert flood.error is not None and flood.error.type == "SandboxError"
    assert len(flood.stdout) <= 65_536
    assert pool.run("ans = 3").ans == 3.0


def test_answers_are_normalised_by_the_host(pool):
    raw = pool.run(attacks.RAW_ANSWERS, timeout_s=10)
    assert raw.error is None and raw.ans == 42.0  # PoT's floatify, applied in the host
    assert raw.duration_ms < 1e6  # a forged duration is not believed
    nan = pool.run(attacks.NAN_ANSWER, timeout_s=10)
    assert nan.error is None and nan.ans == "nan"  # JSON has no NaN


def test_an_owned_process_gets_no_namespaces_processes_or_tracing(pool):
    result = pool.run(attacks.ESCALATE, timeout_s=10)
    assert result.error is None, result.error
    out = json.loads(result.ans)
    for name, (value, _) in out.items():
        assert value == -1, (name, out)
