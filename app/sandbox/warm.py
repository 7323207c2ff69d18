"""The warm parent: a zygote inside the sandbox that preloads a profile and starts one run per
program, each in a PID and IPC namespace of its own. It never sees a client's data.

Started by :class:`app.sandbox.host.WarmProcess` as
``python -c "from app.sandbox.warm import main; main()"``, inside bubblewrap when available,
with a ``SOCK_SEQPACKET`` control socket as its stdin. Control messages are one JSON object a
datagram:

host -> warm   ``{"op": "init", "profile": "pkg.mod:NAME", "read_roots": [...], "drop_uid": n,
                   "cpu_limit_s": n, "memory_mb": n, "max_output_chars": n}``
warm -> host   ``{"op": "ready", "pid": n, "seccomp": bool, "uid": n, "per_run_namespaces": bool}``
host -> warm   ``{"op": "spawn", "id": n}`` carrying two pipe ends (SCM_RIGHTS): the read end of
               the run's request pipe and the write end of its result pipe
warm -> host   ``{"op": "spawned", "id": n}``
               (a spawn first ends every earlier run, as ``end`` does)
host -> warm   ``{"op": "end", "id": n}``: kill the run (and so everything in its namespace)
warm -> host   ``{"op": "ended", "id": n, "status": waitpid status}``

The host writes the program to the run's request pipe and reads its frames (results and host
calls) from the result pipe itself (:mod:`app.sandbox.protocol`); this process only forks,
kills and reaps. So a spare forked for the next client copies a memory that held no earlier
client's program or output. A run is the first process (PID 1) of a new PID namespace: when the
host ends it, SIGKILL from this ancestor namespace kills it and the kernel kills every process
left in its namespace; its IPC namespace (and any SysV segment in it) goes with it.
"""

from __future__ import annotations

import _socket
import array
import ctypes
import gc
import importlib
import json
import os
import resource
import signal
import sys

TYPE_CHECKING = False  # typing stays out of the warm parent (see app.sandbox.profiles)
if TYPE_CHECKING:
    from typing import Any

from app.sandbox import protocol, seccomp
from app.sandbox.profiles import load_profile
from app.sandbox.runner import ChildLimits, _Lockdown, child_main, inherited_limits, make_builtins, rehearse

_CLONE_NEWIPC = 0x08000000
_CLONE_NEWUSER = 0x10000000
_CLONE_NEWPID = 0x20000000
_NR_CLONE = 56  # x86_64
_RUN_NAMESPACES = _CLONE_NEWPID | _CLONE_NEWIPC
_PR_SET_DUMPABLE = 4
_MAX_CONTROL_BYTES = 1 << 20
_FD_BYTES = array.array("i").itemsize


def _vm_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")


def _libc() -> ctypes.CDLL:
    return ctypes.PyDLL(None, use_errno=True)


def _fork_function(namespaces: int):
    """How this process starts a run: ``clone`` with new PID and IPC namespaces (``namespaces``)
    when it may, else libc's ``fork``; both without the interpreter's at-fork hooks.

    ``os.fork`` runs Python's at-fork hooks in every child (random's reseed, threading's lock
    re-initialisation): code that costs a child a fifth of a millisecond and copies dozens of
    pages. This process has one thread, so the state those hooks repair cannot be inconsistent;
    random is reseeded by the import guard instead (runner._RESEED). The raw ``clone`` system
    call behaves as ``fork`` here (no new stack, SIGCHLD to the parent) and takes namespace
    flags, which libc's ``fork`` cannot; glibc's cached thread id in the child is then the
    parent's, which nothing a run does compares with ``gettid()``.
    """
    libc = _libc()
    if namespaces:
        syscall = libc.syscall
        syscall.restype = ctypes.c_long
        flags = ctypes.c_long(namespaces | signal.SIGCHLD)
        zero = ctypes.c_long(0)

        def fork() -> int:
            pid = syscall(ctypes.c_long(_NR_CLONE), flags, zero, zero, zero, zero)
            if pid < 0:
                raise OSError(ctypes.get_errno(), "clone failed")
            return pid

        return fork
    libc_fork = libc.fork
    libc_fork.restype = ctypes.c_int
    libc_fork.argtypes = ()

    def plain_fork() -> int:
        pid = libc_fork()
        if pid < 0:
            raise OSError(ctypes.get_errno(), "fork failed")
        return pid

    return plain_fork


def _can_clone_namespaces() -> int:
    """The namespace flags a run can get here (0 when none): try one clone that exits at once.

    Inside bubblewrap this process holds CAP_SYS_ADMIN in the sandbox's user namespace for
    exactly this. Elsewhere it needs root, or a user namespace of its own (tried once)."""
    if not seccomp.seccomp_supported():  # the clone numbers below are x86_64's
        return 0
    fork = _fork_function(_RUN_NAMESPACES)
    for attempt in range(2):
        try:
            pid = fork()
        except OSError:
            if attempt == 0 and _libc().unshare(_CLONE_NEWUSER) == 0:
                continue
            return 0
        if pid == 0:
            os._exit(0)
        os.waitpid(pid, 0)
        return _RUN_NAMESPACES
    return 0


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


class WarmParent:
    def __init__(self, control: _socket.socket) -> None:
        self.control = control
        self.runs: dict[int, int] = {}  # run id -> pid
        self.devnull = os.open(os.devnull, os.O_RDWR)

    # --- control channel ------------------------------------------------------------------
    def recv(self) -> tuple[dict[str, Any], list[int]]:
        data, ancillary, _, _ = self.control.recvmsg(_MAX_CONTROL_BYTES,
                                                     _socket.CMSG_SPACE(4 * _FD_BYTES))
        fds: list[int] = []
        for level, kind, payload in ancillary:
            if level == _socket.SOL_SOCKET and kind == _socket.SCM_RIGHTS:
                received = array.array("i")
                received.frombytes(payload[: len(payload) - len(payload) % _FD_BYTES])
                fds.extend(received)
        if not data:
            raise EOFError("the host closed the control socket")
        return json.loads(data), fds

    def send(self, message: dict[str, Any]) -> None:
        self.control.send(json.dumps(message, separators=(",", ":")).encode())

    # --- start ----------------------------------------------------------------------------
    def start(self) -> None:
        init, _ = self.recv()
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
        self.namespaces = _can_clone_namespaces()
        # No run (nor anything else with this uid) may read this process's memory or trace it.
        _libc().prctl(_PR_SET_DUMPABLE, 0, 0, 0, 0)
        self.builtins_table = make_builtins(self.profile.allowed_imports)
        self.child_filter = None
        seccomp.prepare()
        try:
            # keep only what starting a run's namespaces takes; a run drops that too
            seccomp.drop_capabilities(keep_sys_admin=bool(self.namespaces))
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
        self.fork = _fork_function(self.namespaces)
        self.send({"op": "ready", "pid": os.getpid(), "uid": os.getuid(),
                   "seccomp": self.use_seccomp, "profile": self.profile.name,
                   "per_run_namespaces": bool(self.namespaces)})

    # --- serve ----------------------------------------------------------------------------
    def serve(self) -> None:
        while True:
            try:
                message, fds = self.recv()
            except (OSError, EOFError, ValueError):
                break
            op = message.get("op")
            if op == "spawn" and len(fds) == 2:
                self.spawn(int(message["id"]), fds[0], fds[1])
            elif op == "end":
                run_id = int(message["id"])
                status, killed = self.end(run_id)
                self.send({"op": "ended", "id": run_id, "status": status, "killed": killed})
            elif op == "exit":
                break
            for fd in fds if op != "spawn" or len(fds) != 2 else ():
                os.close(fd)
        for run_id in list(self.runs):
            self.end(run_id)

    def spawn(self, run_id: int, request_fd: int, result_fd: int) -> None:
        for old in list(self.runs):  # one run at a time: none may see the next
            self.end(old)
        pid = self.fork()
        if pid == 0:
            try:
                os.close(self.control.detach())  # a run never talks to the host through it
                os.dup2(self.devnull, 2)
            except BaseException:  # noqa: BLE001 - nothing may run with the control socket open
                os._exit(70)
            child_main(protocol.Reader(request_fd), result_fd, self.profile, self.state,
                       self.limits, child_filter=self.child_filter,
                       builtins_table=self.builtins_table, lockdown=self.lockdown,
                       drop_capabilities=bool(self.namespaces))
        os.close(request_fd)
        os.close(result_fd)
        self.runs[run_id] = pid
        self.send({"op": "spawned", "id": run_id})

    def end(self, run_id: int) -> tuple[int | None, bool]:
        """Kill the run and reap it (its namespace's other processes die with it): its wait
        status, and whether it was still running (so this kill ended it)."""
        pid = self.runs.pop(run_id, None)
        if pid is None:
            return None, False
        done, status = os.waitpid(pid, os.WNOHANG)
        killed = not done
        if killed:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            _, status = os.waitpid(pid, 0)
        if not self.namespaces:
            self._reap_strays()
        return status, killed

    @staticmethod
    def _reap_strays() -> None:
        while True:
            try:
                pid, _ = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                return
            if not pid:
                return


def main() -> None:
    control = _socket.socket(fileno=os.dup(0))
    devnull = os.open(os.devnull, os.O_RDWR)
    os.dup2(devnull, 0)
    os.dup2(devnull, 1)
    os.close(devnull)
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    parent = WarmParent(control)
    parent.start()
    parent.serve()


if __name__ == "__main__":
    main()
