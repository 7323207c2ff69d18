"""The warm parent: runs inside the sandbox, preloads a profile, forks one child per program.

Started by :class:`app.sandbox.pool.WarmProcess` as
``python -c "from app.sandbox.warm import main; main()"``, inside bubblewrap when available. It
talks to the host over its stdin/stdout with :mod:`app.sandbox.protocol` frames:

host -> warm   ``{"op": "init", "profile": "pkg.mod:NAME", "read_roots": [...], "drop_uid": n,
                   "cpu_limit_s": n, "memory_mb": n, "max_output_chars": n}``
warm -> host   ``{"op": "ready", "pid": n, "seccomp": bool, "uid": n}``
host -> warm   ``{"op": "run", "code": str, "timeout_s": f, "context": {...}}``
warm -> host   zero or more ``{"op": "call", "name", "args", "kwargs"}``, each answered by
               host -> warm ``{"op": "reply", "value": ...}`` or ``{"op": "reply", "error": str}``
warm -> host   ``{"op": "result", "ans", "stdout", "stderr", "error", "duration_ms"}``

The warm parent enforces the wall-clock timeout (time spent in host calls does not count), the
frame size, and reaps its children; a child is killed with SIGKILL when it runs out of time.
"""

from __future__ import annotations

import gc
import importlib
import os
import resource
import signal
import sys
import time
from collections import namedtuple

TYPE_CHECKING = False  # typing stays out of the warm parent (see app.sandbox.profiles)
if TYPE_CHECKING:
    from typing import Any

from app.sandbox import protocol, seccomp
from app.sandbox.profiles import load_profile
from app.sandbox.runner import (ChildLimits, _Lockdown, child_main, inherited_limits,
                                make_builtins, rehearse)

_SIGNAL_MEANINGS = {
    signal.SIGKILL: ("Killed", "the program was killed (SIGKILL)"),
    signal.SIGXCPU: ("CPULimitExceeded", "the program used up its CPU time"),
    signal.SIGSEGV: ("Crashed", "the program crashed (SIGSEGV)"),
    signal.SIGXFSZ: ("SandboxViolation", "the program tried to write a file (SIGXFSZ)"),
    signal.SIGSYS: ("SandboxViolation", "the program made a forbidden system call (SIGSYS)"),
    signal.SIGABRT: ("Crashed", "the program aborted (SIGABRT)"),
}


def _vm_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")


def _fork_function():
    """``fork`` for the warm parent: libc's own when this process has one thread, else os.fork.

    ``os.fork`` runs the interpreter's at-fork hooks in every child (random's reseed, and
    threading's lock re-initialisation when it is imported): Python code that costs a child a
    fifth of a millisecond and copies dozens of pages. With a single thread the state those
    hooks repair cannot be inconsistent (no other thread holds a lock), so libc's fork, called
    with the GIL held, is enough. What a child loses is random's reseed, which the sandbox's
    import guard does instead when a program imports random or numpy (runner._RESEED).
    """
    try:
        single = len(os.listdir("/proc/self/task")) == 1
    except OSError:
        single = False
    if not single:
        return os.fork
    import ctypes

    libc_fork = ctypes.PyDLL(None, use_errno=True).fork
    libc_fork.restype = ctypes.c_int
    libc_fork.argtypes = ()

    def fork() -> int:
        pid = libc_fork()
        if pid < 0:
            raise OSError(ctypes.get_errno(), "fork failed")
        return pid

    return fork


def _probe_seccomp() -> bool:
    """Fork a child that installs the filter and checks that a socket is refused."""
    if not seccomp.seccomp_supported():
        return False
    seccomp.prepare()
    pid = os.fork()
    if pid == 0:
        ok = False
        try:
            seccomp.install_filter()
            import socket

            try:
                socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            except PermissionError:
                ok = True
        finally:
            os._exit(0 if ok else 1)
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status) == 0


_Spare = namedtuple("_Spare", "pid from_child to_child")


class WarmParent:
    def __init__(self, host_in: int, host_out: int) -> None:
        self.host = protocol.Reader(host_in)
        self.host_out = host_out
        self.pending: set[int] = set()
        self.spare: _Spare | None = None
        self.devnull = os.open(os.devnull, os.O_RDWR)

    def start(self) -> None:
        init = self.host.recv()
        self.profile = load_profile(init["profile"])
        for name in self.profile.preload:
            importlib.import_module(name)
        self.state = self.profile.setup() if self.profile.setup else None
        self.read_roots = tuple(init.get("read_roots") or ())
        self.use_seccomp = bool(init.get("seccomp", True)) and _probe_seccomp()
        drop_uid = init.get("drop_uid")
        if drop_uid is not None and os.geteuid() == 0:
            os.setgroups([])
            os.setgid(drop_uid)
            os.setuid(drop_uid)
        self.builtins_table = make_builtins(self.profile.allowed_imports)
        self.child_filter = None
        seccomp.prepare()
        try:
            seccomp.drop_capabilities()  # root keeps its uid, not its privileges
        except (OSError, AttributeError):
            pass
        if self.use_seccomp:
            seccomp.install_parent_filter()
            self.child_filter = seccomp.ChildFilter(self.profile.allow_threads)
        self.lockdown = _Lockdown(self.read_roots)
        sys.addaudithook(self.lockdown)
        limits = ChildLimits(cpu_s=int(init.get("cpu_limit_s", 62)),
                             memory_mb=int(init.get("memory_mb", 512)),
                             max_output_chars=int(init.get("max_output_chars", 65536)),
                             base_vm_bytes=0)
        rehearse(self.profile, self.state, limits, self.builtins_table, self.lockdown)
        gc.collect()
        gc.freeze()  # children then leave the preloaded objects' pages unshared-untouched
        self.limits = limits._replace(base_vm_bytes=_vm_bytes())
        inherited_limits(self.limits)
        self.fork = _fork_function()
        self.spare = self._fork_spare()
        protocol.send(self.host_out, {"op": "ready", "pid": os.getpid(), "uid": os.getuid(),
                                      "seccomp": self.use_seccomp, "profile": self.profile.name})

    def serve(self) -> None:
        while True:
            try:
                request, frame = self.host.recv_frame()
            except protocol.ProtocolError:
                return
            if request.get("op") == "run":
                protocol.send_frame(self.host_out, self.run(request, frame))
                self._reap()
                self.spare = self._fork_spare()  # off the next request's critical path
            elif request.get("op") == "exit":
                return

    def _reap(self, block: bool = False) -> None:
        for pid in list(self.pending):
            try:
                done, _ = os.waitpid(pid, 0 if block else os.WNOHANG)
            except ChildProcessError:
                done = pid
            if done:
                self.pending.discard(pid)

    def _fork_spare(self) -> "_Spare":
        """Fork the child that will run the next program; it waits for its request."""
        to_parent_r, to_parent_w = os.pipe()
        to_child_r, to_child_w = os.pipe()
        pid = self.fork()
        if pid == 0:
            os.close(to_parent_r)
            os.close(to_child_w)
            os.close(self.host.fd)
            os.close(self.host_out)
            os.dup2(self.devnull, 2)
            child_main(protocol.Reader(to_child_r), to_parent_w, self.profile, self.state,
                       self.limits, child_filter=self.child_filter,
                       builtins_table=self.builtins_table, lockdown=self.lockdown)
        os.close(to_parent_w)
        os.close(to_child_r)
        return _Spare(pid, to_parent_r, to_child_w)

    def run(self, request: dict[str, Any], frame: bytes) -> bytes:
        """Run one program in the spare; returns the result frame for the host. The request
        and a well-formed result travel as they came: relaying them costs no re-encoding."""
        spare, self.spare = self.spare or self._fork_spare(), None
        started = time.perf_counter()
        try:
            protocol.send_frame(spare.to_child, frame)
            return self._supervise(spare.pid, request, protocol.Reader(spare.from_child),
                                   spare.to_child, started)
        except OSError:
            return protocol.encode(self._ended(spare.pid, started, "pipe closed",
                                               time.monotonic() + float(request["timeout_s"])))
        finally:
            os.close(spare.from_child)
            os.close(spare.to_child)

    def _supervise(self, pid, request, child, to_child, started) -> bytes:
        timeout_s = float(request["timeout_s"])
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                message, frame = child.recv_frame(deadline)
            except protocol.FrameTimeout:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return protocol.encode(_failure(
                    "Timeout", f"the program did not finish within {timeout_s:g} s and was "
                    "stopped", started))
            except protocol.ProtocolError as exc:
                return protocol.encode(self._ended(pid, started, str(exc), deadline))
            op = message.get("op")
            if op == "result":
                self.pending.add(pid)  # reaped before the next fork, off the critical path
                return frame  # the host reads only the result's known keys
            if op == "call":
                waited = time.monotonic()
                protocol.send(self.host_out, {"op": "call", "name": str(message.get("name")),
                                              "args": message.get("args") or [],
                                              "kwargs": message.get("kwargs") or {}})
                reply = self.host.recv()
                deadline += time.monotonic() - waited
                try:
                    protocol.send(to_child, {"op": "reply", "value": reply.get("value"),
                                             "error": reply.get("error")})
                except OSError:
                    pass  # the child died meanwhile; its end of file says so next
                continue
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return protocol.encode(_failure(
                "SandboxError", f"the program's process sent an unknown frame {op!r}", started))

    def _ended(self, pid: int, started: float, why: str,
               deadline: float | None = None) -> dict[str, Any]:
        if why != "pipe closed":  # alive, but it sent something that is not a frame
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return _failure("SandboxError", f"the program's process sent a bad result ({why})",
                            started)
        # It closed its pipe: it is exiting, or (hostile) it closed the pipe and runs on.
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            if deadline is not None and time.monotonic() > deadline:
                os.kill(pid, signal.SIGKILL)
                os.waitpid(pid, 0)
                return _failure("Timeout", "the program did not finish in time and was stopped",
                                started)
            time.sleep(0.001)
        if os.WIFSIGNALED(status):
            sig = os.WTERMSIG(status)
            type_, message = _SIGNAL_MEANINGS.get(
                sig, ("Killed", f"the program was killed by {signal.Signals(sig).name}"))
            if sig == signal.SIGKILL:
                type_, message = "Killed", "the program was killed (out of memory or a limit)"
            return _failure(type_, message, started)
        code = os.waitstatus_to_exitcode(status)
        return _failure("Crashed", f"the program's process ended with status {code} ({why})",
                        started)


def _failure(type_: str, message: str, started: float) -> dict[str, Any]:
    return {"op": "result", "ans": None, "stdout": "", "stderr": "",
            "error": {"type": type_, "message": message, "line": None},
            "duration_ms": (time.perf_counter() - started) * 1000}


def main() -> None:
    host_in, host_out = os.dup(0), os.dup(1)
    devnull = os.open(os.devnull, os.O_RDWR)
    os.dup2(devnull, 0)
    os.dup2(devnull, 1)
    os.close(devnull)
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    parent = WarmParent(host_in, host_out)
    parent.start()
    parent.serve()


if __name__ == "__main__":
    main()
