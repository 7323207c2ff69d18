"""The OS-level layers on their own: the seccomp filter, and the fallback without namespaces."""

import errno
import os
import socket

import pytest

from app.sandbox import Sandbox, seccomp


def _in_filtered_child(check) -> int:
    """Run ``check`` in a forked child under the filter; its exit code is the result."""
    pid = os.fork()
    if pid == 0:
        code = 99
        try:
            seccomp.install_filter()
            code = check()
        finally:
            os._exit(code)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status)


def _refused(call, *codes) -> int:
    try:
        call()
    except OSError as exc:
        return 0 if exc.errno in codes else 2
    return 1


pytestmark = pytest.mark.skipif(not seccomp.seccomp_supported(), reason="no seccomp here")


def test_seccomp_refuses_new_processes():
    assert _in_filtered_child(lambda: _refused(os.fork, errno.EPERM, errno.EAGAIN)) == 0
    assert _in_filtered_child(
        lambda: _refused(lambda: os.execv("/bin/true", ["true"]), errno.EPERM)) == 0


def test_seccomp_refuses_sockets():
    assert _in_filtered_child(lambda: _refused(socket.socket, errno.EPERM)) == 0


def test_seccomp_refuses_writes_but_not_reads(tmp_path):
    target = tmp_path / "written"

    def check():
        with open("/proc/self/status") as f:
            f.read()
        return _refused(lambda: open(target, "w"), errno.EROFS)

    assert _in_filtered_child(check) == 0
    assert not target.exists()


def test_seccomp_refuses_signals_to_other_processes():
    parent = os.getpid()
    assert _in_filtered_child(lambda: _refused(lambda: os.kill(parent, 0), errno.EPERM)) == 0


def test_fallback_without_namespaces_still_stops_escapes(tmp_path):
    from pathlib import Path

    hostile = Path(__file__).resolve().parents[2] / "data" / "hostile"
    with Sandbox(workers=1, isolation_mode="process") as pool:
        assert pool.status()["bubblewrap"] is False
        assert pool.status()["level"] == "seccomp"
        for name in ("05_fork_bomb_via_escape.py", "21_os_system_via_escape.py",
                     "16_delete_via_escape.py", "15_write_via_numpy.py", "12_read_via_numpy.py",
                     "31_ctypes_via_numpy.py", "33_kill_parent_via_escape.py"):
            r = pool.run((hostile / name).read_text(), timeout_s=2)
            assert r.error is not None and r.error.type == "SandboxViolation", (name, r.error)
        assert pool.run("ans = 1").ans == 1.0
