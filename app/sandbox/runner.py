"""The child side: lock the forked process down, run one program, send back one result frame.

Everything here runs in a child of the warm parent, inside the sandbox. The locks, outermost
first: the namespaces bubblewrap put the warm parent in (when available), then per child rlimits,
no capabilities, the seccomp filter, an audit hook that refuses files, processes, sockets and
ctypes, and finally Python-level guards (an import allow-list, no dunder escapes, no ``open``).
The Python-level guards only make the errors clear; the OS-level ones are the boundary.
"""

from __future__ import annotations

import builtins
import io
import os
import resource
import sys
import time
import traceback
import types
from collections import namedtuple

TYPE_CHECKING = False  # typing stays out of the warm parent (see app.sandbox.profiles)
if TYPE_CHECKING:
    import ast
    from collections.abc import Callable
    from typing import Any

from app.sandbox import protocol, seccomp
from app.sandbox.profiles import Profile

PROGRAM_FILENAME = "<program>"
MAX_ANSWER_CHARS = 10_000
MAX_MESSAGE_CHARS = 2_000


class SandboxViolation(PermissionError):
    """The program tried something the sandbox does not allow."""


class HostCallError(RuntimeError):
    """The host could not answer a call the program made."""


class _OutputLimit(BaseException):
    pass


# Attribute and variable names that only serve to climb out of the restricted globals.
BLOCKED_NAMES = frozenset(
    {
        "__class__", "__base__", "__bases__", "__mro__", "__subclasses__", "__globals__",
        "__builtins__", "__code__", "__closure__", "__dict__", "__getattribute__", "__reduce__",
        "__reduce_ex__", "__self__", "__func__", "__loader__", "__spec__", "__traceback__",
        "__defaults__", "__kwdefaults__", "__subclasshook__", "__objclass__", "__wrapped__",
        "__init_subclass__", "__import__", "__getstate__", "__setstate__",
        "f_globals", "f_locals", "f_builtins", "f_back", "f_code", "tb_frame", "tb_next",
        "gi_frame", "gi_code", "cr_frame", "cr_code", "ag_frame", "ag_code", "co_code",
    }
)

_WRITE_MODES = set("wax+")
_DENIED_EVENT_PREFIXES = ("socket.", "ctypes.", "subprocess.", "shutil.", "winreg.", "msvcrt.")
_DENIED_EVENTS = frozenset(
    {
        "os.system", "os.exec", "os.posix_spawn", "os.spawn", "os.fork", "os.forkpty",
        "os.startfile", "pty.spawn", "os.kill", "os.killpg", "signal.pthread_kill",
        "os.remove", "os.rename", "os.rmdir", "os.mkdir", "os.chmod", "os.chown", "os.link",
        "os.symlink", "os.truncate", "os.utime", "os.chflags", "os.lchflags", "os.setxattr",
        "os.removexattr", "os.putenv", "os.unsetenv", "os.chdir",
        "os.listxattr", "os.getxattr", "mmap.__new__", "resource.setrlimit", "resource.prlimit",
        "sys.addaudithook", "sys.setrecursionlimit", "fcntl.ioctl", "fcntl.fcntl", "webbrowser.open",
        "urllib.Request", "ftplib.connect", "http.client.connect", "smtplib.connect",
        "telnetlib.Telnet.open", "imaplib.open", "poplib.connect", "nntplib.connect",
        "sqlite3.connect", "os.add_dll_directory", "glob.glob", "tempfile.mkstemp",
        "tempfile.mkdtemp", "gc.get_objects", "gc.get_referrers", "gc.get_referents",
        "sys._current_frames",
    }
)


class _Lockdown:
    """The audit hook: refuses an event by raising SandboxViolation in the code that caused it."""

    def __init__(self, read_roots: tuple[str, ...]) -> None:
        self.read_roots = read_roots
        self.active = False

    def __call__(self, event: str, args: tuple) -> None:
        if not self.active:
            return
        if event == "open":
            self._check_open(args)
        elif event in ("os.listdir", "os.scandir"):
            self._check_read(args[0] if args else ".")
        elif event in _DENIED_EVENTS or event.startswith(_DENIED_EVENT_PREFIXES):
            raise SandboxViolation(f"the sandbox does not allow {event}")

    def _check_open(self, args: tuple) -> None:
        path, mode, flags = (tuple(args) + (None, None, None))[:3]
        if isinstance(mode, str) and _WRITE_MODES & set(mode):
            raise SandboxViolation(f"the sandbox does not allow writing files ({path!r})")
        if isinstance(flags, int) and flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_TRUNC):
            raise SandboxViolation(f"the sandbox does not allow writing files ({path!r})")
        if isinstance(path, int):
            raise SandboxViolation("the sandbox does not allow opening file descriptors")
        self._check_read(path)

    def _check_read(self, path: Any) -> None:
        if isinstance(path, int):
            raise SandboxViolation("the sandbox does not allow opening file descriptors")
        if isinstance(path, bytes):
            path = os.fsdecode(path)
        real = os.path.realpath(str(path))
        if not any(real == root or real.startswith(root.rstrip("/") + "/") for root in self.read_roots):
            raise SandboxViolation(f"the sandbox does not allow reading {path!r}")


class BoundedOutput(io.TextIOBase):
    """A text stream that keeps at most ``limit`` characters and stops the program past them."""

    def __init__(self, limit: int, name: str, on_overflow: Callable[[], None] | None = None) -> None:
        self.limit = limit
        self.name_ = name
        self.on_overflow = on_overflow
        self.parts: list[str] = []
        self.size = 0
        self.overflowed = False

    def writable(self) -> bool:
        return True

    def write(self, text: str) -> int:
        if not isinstance(text, str):
            raise TypeError(f"write() argument must be str, not {type(text).__name__}")
        room = self.limit - self.size
        if len(text) > room:
            self.parts.append(text[: max(room, 0)])
            self.size = self.limit
            self.overflowed = True
            if self.on_overflow is not None:
                self.on_overflow()  # reports and ends the process: a program cannot catch it
            raise _OutputLimit()
        self.parts.append(text)
        self.size += len(text)
        return len(text)

    def getvalue(self) -> str:
        return "".join(self.parts)


class HostChannel:
    """Lets profile code in the child call functions that the host process answers.

    ``host.call("parse_obj_name", "the red block", objects)`` sends the call over the child's
    pipe; the warm parent relays it to the host, whose handler's return value (JSON) comes back
    as the result. The time the host takes does not count against the program's timeout.
    """

    def __init__(self, out_fd: int, reader: protocol.Reader) -> None:
        self._out = out_fd
        self._reader = reader

    def call(self, name: str, *args: Any, **kwargs: Any) -> Any:
        protocol.send(self._out, {"op": "call", "name": name, "args": list(args), "kwargs": kwargs})
        reply = self._reader.recv()
        if reply.get("error") is not None:
            raise HostCallError(f"{name}: {reply['error']}")
        return reply.get("value")


def find_blocked_name(tree: ast.AST) -> tuple[str, int] | None:
    """The first escape-only name the program uses, with its line, or None."""
    import ast  # only for reporting: the warm parent does not preload it (1.5 MB a fork)

    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr in BLOCKED_NAMES:
            return node.attr, node.lineno
        if isinstance(node, ast.Name) and node.id in BLOCKED_NAMES:
            return node.id, node.lineno
    return None


def blocked_name_in_code(code: types.CodeType) -> str | None:
    """The first escape-only name a compiled program (or a function in it) uses, or None.

    Attribute, global and import names live in ``co_names``, locals in ``co_varnames``, so this
    sees every name :func:`find_blocked_name` sees without building Python AST objects, which
    costs a freshly forked child more than compiling does. (Cell variables are left out: the
    compiler itself adds ``__class__`` there for ``super()``.)"""
    todo = [code]
    while todo:
        current = todo.pop()
        for name in current.co_names:
            if name in BLOCKED_NAMES:
                return name
        for name in current.co_varnames:
            if name in BLOCKED_NAMES:
                return name
        todo.extend(c for c in current.co_consts if isinstance(c, types.CodeType))
    return None


def blocked_name_line(source: str, name: str) -> int | None:
    """Where ``name`` first appears as a name or attribute in ``source`` (for the error)."""
    import ast

    try:
        found = find_blocked_name(ast.parse(source))
    except (SyntaxError, ValueError, MemoryError, RecursionError):
        return None
    return found[1] if found and found[0] == name else None


def _denied(name: str, why: str):
    def refuse(*args: Any, **kwargs: Any) -> Any:
        raise SandboxViolation(f"{name}() is not available in the sandbox: {why}")

    refuse.__name__ = name
    return refuse


def _reseed_random() -> None:
    sys.modules["random"].seed()


def _reseed_numpy() -> None:
    if "numpy.random" in sys.modules:
        sys.modules["numpy.random"].seed()


# A child is forked without the interpreter's at-fork hooks (see app.sandbox.warm), so the
# random generators a warm parent preloaded would start every program from the same state; a
# program's first import of them draws a fresh seed from the OS instead, as a new process would.
_RESEED = {"random": _reseed_random, "numpy": _reseed_numpy}


def make_builtins(allowed_imports: frozenset[str]) -> dict[str, Any]:
    """A copy of the builtins with imports limited to ``allowed_imports`` and no file or
    interpreter access."""
    real_import = builtins.__import__
    allowed_text = ", ".join(sorted(allowed_imports))

    reseeded: set[str] = set()

    def guarded_import(name, globals=None, locals=None, fromlist=(), level=0):
        top = name.partition(".")[0]
        if level != 0 or top not in allowed_imports:
            raise ImportError(
                f"import of '{name}' is not allowed in the sandbox (allowed: {allowed_text})"
            )
        module = real_import(name, globals, locals, fromlist, level)
        if top in _RESEED and top not in reseeded:
            reseeded.add(top)
            _RESEED[top]()
        return module

    def guarded_getattr(obj, name, *default):
        if isinstance(name, str) and name in BLOCKED_NAMES:
            raise SandboxViolation(f"access to '{name}' is not allowed in the sandbox")
        return getattr(obj, name, *default)

    def guarded_setattr(obj, name, value):
        if isinstance(name, str) and name.startswith("__"):
            raise SandboxViolation(f"setting '{name}' is not allowed in the sandbox")
        return setattr(obj, name, value)

    def program_exit(code: Any = None):
        raise SystemExit(code)

    table = dict(builtins.__dict__)
    table.update(
        __import__=guarded_import,
        getattr=guarded_getattr,
        setattr=guarded_setattr,
        open=_denied("open", "programs cannot read or write files"),
        input=_denied("input", "programs have no input"),
        breakpoint=_denied("breakpoint", "programs cannot be debugged"),
        help=_denied("help", "programs have no help"),
        exit=program_exit,
        quit=program_exit,
    )
    for name in ("copyright", "credits", "license"):
        table.pop(name, None)
    return table


def program_line(tb) -> int | None:
    """The line, in the user's program, of the innermost frame of ``tb`` that is in it."""
    line = None
    for frame, lineno in traceback.walk_tb(tb):
        if frame.f_code.co_filename == PROGRAM_FILENAME:
            line = lineno
    return line


def _error(type_: str, message: str, line: int | None = None) -> dict[str, Any]:
    return {"type": type_, "message": message[:MAX_MESSAGE_CHARS], "line": line}


def describe_exception(exc: BaseException, memory_mb: int) -> dict[str, Any]:
    if isinstance(exc, SyntaxError):
        return _error(type(exc).__name__, exc.msg or str(exc), exc.lineno)
    line = program_line(exc.__traceback__)
    try:
        message = str(exc)
    except Exception:
        message = "<unprintable exception>"
    if isinstance(exc, MemoryError) and not message:
        message = f"the program ran out of memory (limit {memory_mb} MB)"
    if isinstance(exc, SystemExit):
        message = f"the program called exit({exc.code!r})"
    return _error(type(exc).__name__, message, line)


def _jsonable_answer(ans: Any) -> Any:
    if isinstance(ans, str) and len(ans) > MAX_ANSWER_CHARS:
        return ans[:MAX_ANSWER_CHARS]
    if ans is None or isinstance(ans, (bool, int, float, str)):
        return ans
    if isinstance(ans, (list, tuple, dict)):
        return ans  # profiles return JSON-shaped data; the encoder reprs what it cannot encode
    return repr(ans)[:MAX_ANSWER_CHARS]


class ChildLimits(namedtuple("_ChildLimits", "cpu_s memory_mb max_output_chars base_vm_bytes")):
    """Limits every child of one warm parent gets (set before its request arrives)."""

    __slots__ = ()


def inherited_limits(limits: ChildLimits) -> None:
    """The rlimits that the warm parent can hold itself, set once before its first fork so that
    every child inherits them: no file writes, no core dumps, the address-space cap. (The
    parent writes only to pipes, which RLIMIT_FSIZE does not cover, and stays far below the
    cap.) A child would pay a system call and some page copies for each of them."""
    memory = limits.base_vm_bytes + limits.memory_mb * 1024 * 1024
    for which, value in ((resource.RLIMIT_AS, memory), (resource.RLIMIT_FSIZE, 0),
                         (resource.RLIMIT_CORE, 0)):
        resource.setrlimit(which, (value, value))


def lock_down(limits: ChildLimits, *, allow_threads: bool,
              child_filter: seccomp.ChildFilter | None) -> None:
    """What only the child can set: its own CPU time, no new processes, and the child's
    seccomp filter. (The warm parent already dropped its capabilities, installed its own,
    wider filter and set :func:`inherited_limits`.)"""
    resource.setrlimit(resource.RLIMIT_CPU, (limits.cpu_s, limits.cpu_s))
    if not allow_threads:
        resource.setrlimit(resource.RLIMIT_NPROC, (0, 0))
    if child_filter is not None:
        child_filter.install()


_WARM_UP_PROGRAM = ("x = [i * 1.5 for i in range(3)]\nprint('mean', sum(x) / len(x))\n"
                    "ans = round(sum(x) / len(x), 2)\n")


def rehearse(profile: Profile, state: Any, limits: ChildLimits, table: dict[str, Any],
             lockdown: _Lockdown, rounds: int = 10) -> None:
    """Take a small program of ours through a child's whole path (request frame in, compile,
    check, globals, exec with captured output, collect, result frame out) ``rounds`` times in
    the warm parent, before it forks anyone.

    A child's copy of the parent is copy-on-write, and CPython writes to code it runs until the
    code is warmed up and specialised (and sets up parser, compiler and JSON state on first use).
    Done here once, that state is shared; otherwise every child would redo it and copy the pages
    it lives on. The audit hook is active during the rehearsal (the program opens nothing), so
    its checks are rehearsed too; sys.stdout, sys.stderr and the hook are restored after."""
    request = {"op": "run", "code": _WARM_UP_PROGRAM, "timeout_s": 5.0, "context": {}}
    saved = sys.stdout, sys.stderr
    read_fd, write_fd = os.pipe()
    try:
        for _ in range(rounds):
            protocol.send(write_fd, request)
            reader = protocol.Reader(read_fd)
            result = _run(reader.recv(), profile, state, write_fd, reader, limits, table,
                          lockdown)
            lockdown.active = False
            sys.stdout, sys.stderr = saved
            protocol.send(write_fd, {"op": "result", **result})
            reader.recv()
    finally:
        lockdown.active = False
        sys.stdout, sys.stderr = saved
        os.close(read_fd)
        os.close(write_fd)


def child_main(
    reader: protocol.Reader,
    to_parent: int,
    profile: Profile,
    state: Any,
    limits: ChildLimits,
    *,
    child_filter: seccomp.ChildFilter | None,
    builtins_table: dict[str, Any],
    lockdown: _Lockdown,
    drop_capabilities: bool = False,
) -> None:
    """A freshly forked spare: lock down, wait for one request, run it, report; never returns.

    Everything that does not depend on the program happens before the request arrives, so the
    request pays only for compiling and running it. ``drop_capabilities``: the warm parent kept
    CAP_SYS_ADMIN to start this run's namespaces; it goes first.
    """
    status = 0
    try:
        if drop_capabilities:
            seccomp.drop_capabilities()
        lock_down(limits, allow_threads=profile.allow_threads, child_filter=child_filter)
        table = builtins_table
        try:
            request = reader.recv()
        except BaseException:  # noqa: BLE001 - the parent went away: nothing to run
            os._exit(0)
        result = _run(request, profile, state, to_parent, reader, limits, table, lockdown)
        protocol.send(to_parent, {"op": "result", **result})
    except BaseException:  # noqa: BLE001 - the child must report, whatever happened
        status = 70
    finally:
        os._exit(status)


def _run(request, profile, state, to_parent, from_parent, limits, table,
         lockdown) -> dict[str, Any]:
    code = request["code"]
    memory_mb = limits.memory_mb
    limit = limits.max_output_chars
    context = request.get("context") or {}
    started = 0.0

    def overflow() -> None:
        error = _error("OutputLimitExceeded", f"the program printed more than {limit} characters")
        try:
            protocol.send(to_parent, {"op": "result", **finish(None, error, started)})
        finally:
            os._exit(0)

    stdout = BoundedOutput(limit, "stdout", overflow)
    stderr = BoundedOutput(limit, "stderr", overflow)

    def finish(ans, error, started) -> dict[str, Any]:
        duration_ms = (time.perf_counter() - started) * 1000 if started else 0.0
        return {"ans": _jsonable_answer(ans), "stdout": stdout.getvalue(),
                "stderr": stderr.getvalue(), "error": error, "duration_ms": duration_ms}

    try:
        program = compile(code, PROGRAM_FILENAME, "exec")
        blocked = blocked_name_in_code(program)
        if blocked:
            return finish(None, _error("SandboxViolation",
                                       f"access to '{blocked}' is not allowed in the sandbox",
                                       blocked_name_line(code, blocked)), 0)
    except (SyntaxError, ValueError, MemoryError, RecursionError) as exc:
        return finish(None, describe_exception(exc, memory_mb), 0)

    host = HostChannel(to_parent, from_parent)
    program_globals = dict(profile.make_globals(state, context, host))
    program_globals["__builtins__"] = table
    program_globals.setdefault("__name__", "__main__")
    lockdown.active = True
    sys.stdout, sys.stderr = stdout, stderr

    started = time.perf_counter()
    try:
        exec(program, program_globals)
    except _OutputLimit:
        return finish(None, _error("OutputLimitExceeded",
                                   f"the program printed more than {limit} characters"), started)
    except BaseException as exc:  # noqa: BLE001 - report every way a program can fail
        if stdout.overflowed or stderr.overflowed:
            return finish(None, _error("OutputLimitExceeded",
                                       f"the program printed more than {limit} characters"), started)
        return finish(None, describe_exception(exc, memory_mb), started)
    duration = time.perf_counter()
    try:
        ans = profile.collect(program_globals, state, context)
    except BaseException as exc:  # noqa: BLE001
        return finish(None, describe_exception(exc, memory_mb), started)
    result = finish(ans, None, started)
    result["duration_ms"] = (duration - started) * 1000
    return result
