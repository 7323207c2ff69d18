"""The host side: a thread-safe set of warm parents (`Sandbox`), each running one program at a time."""

from __future__ import annotations

import itertools
import json
import math
import os
import queue
import signal
import socket
import subprocess
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

from app import metrics
from app.sandbox import isolation, protocol
from app.sandbox.profiles import HEAVY_STDLIB, Profile, load_profile, profile_spec
from app.sandbox.runner import MAX_ANSWER_CHARS, MAX_MESSAGE_CHARS

#: host_handler(name, args, kwargs) -> a JSON-able value; raising sends the error text back
HostHandler = Callable[[str, list, dict], Any]

_START_TIMEOUT_S = 120.0
_CONTROL_TIMEOUT_S = 30.0  # a kill, a reap or a fork: milliseconds, unless the warm parent hangs
_CONTROL_BYTES = 1 << 16


@dataclass
class ProgramError:
    type: str
    message: str
    line: int | None = None

    def as_dict(self) -> dict[str, Any]:
        return {"type": self.type, "message": self.message, "line": self.line}


@dataclass
class RunResult:
    """What one program did. ``error`` is None when it finished without raising."""

    ans: Any
    stdout: str
    error: ProgramError | None
    duration_ms: float
    stderr: str = ""

    @property
    def ok(self) -> bool:
        return self.error is None


class SandboxUnavailable(RuntimeError):
    """No warm parent could be started."""


_SIGNAL_MEANINGS = {
    signal.SIGKILL: ("Killed", "the program was killed (out of memory or a limit)"),
    signal.SIGXCPU: ("CPULimitExceeded", "the program used up its CPU time"),
    signal.SIGSEGV: ("Crashed", "the program crashed (SIGSEGV)"),
    signal.SIGXFSZ: ("SandboxViolation", "the program tried to write a file (SIGXFSZ)"),
    signal.SIGSYS: ("SandboxViolation", "the program made a forbidden system call (SIGSYS)"),
    signal.SIGABRT: ("Crashed", "the program aborted (SIGABRT)"),
    signal.SIGILL: ("Crashed", "the program aborted (SIGILL)"),
}
_MAX_ERROR_TYPE_CHARS = 100
_MAX_ANSWER_DEPTH = 64
#: host calls one run may make (each may be an LLM call, and their time is not the program's)
MAX_HOST_CALLS = 500


def _failure(type_: str, message: str, started: float) -> RunResult:
    return RunResult(None, "", ProgramError(type_, message), (time.perf_counter() - started) * 1e3)


def _ended(ended: tuple[int | None, bool], started: float) -> RunResult:
    """What a run that closed its pipe without a result died of, from its wait status."""
    status, killed = ended
    if status is None:
        return _failure("SandboxError", "the program's process vanished", started)
    if killed:  # alive, with its result pipe closed: it was stopped then
        return _failure("SandboxError", "the program's process closed its result pipe without "
                        "a result and was stopped", started)
    if os.WIFSIGNALED(status):
        sig = os.WTERMSIG(status)
        type_, message = _SIGNAL_MEANINGS.get(
            sig, ("Killed", f"the program was killed by {signal.Signals(sig).name}"))
        return _failure(type_, message, started)
    code = os.waitstatus_to_exitcode(status)
    return _failure("Crashed", f"the program's process ended with status {code} without a "
                    "result", started)


class BadResult(ValueError):
    """A result frame that is not what a run may send."""


def sanitize_answer(value: Any, depth: int = 0) -> Any:
    """An answer as the host keeps it: JSON types only, no NaN or infinity (they are not JSON:
    they become the strings "nan", "inf", "-inf"), strings and nesting bounded."""
    if depth > _MAX_ANSWER_DEPTH:
        raise BadResult(f"the answer nests deeper than {_MAX_ANSWER_DEPTH}")
    if value is None or isinstance(value, (bool, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else repr(value)
    if isinstance(value, str):
        return value[:MAX_ANSWER_CHARS]
    if isinstance(value, list):
        return [sanitize_answer(v, depth + 1) for v in value]
    if isinstance(value, dict):
        return {str(k)[:MAX_ANSWER_CHARS]: sanitize_answer(v, depth + 1) for k, v in value.items()}
    raise BadResult(f"the answer holds a {type(value).__name__}")


def parse_result(message: dict[str, Any], *, max_output_chars: int, elapsed_ms: float,
                 normalize: Callable[[Any], Any] | None = None) -> RunResult:
    """The result frame a run sent, checked and capped here, in the host: the run's process is
    the program's, so nothing it sends is trusted. Output past ``max_output_chars`` is cut and
    reported as OutputLimitExceeded; the answer is sanitised and normalised (``normalize``, the
    profile's) here; a duration beyond the host's own measurement is not believed."""
    stdout, stderr, error = message.get("stdout"), message.get("stderr"), message.get("error")
    if not isinstance(stdout, str) or not isinstance(stderr, str):
        raise BadResult("stdout and stderr must be text")
    program_error: ProgramError | None = None
    if error is not None:
        if not isinstance(error, dict):
            raise BadResult("error must be an object")
        line = error.get("line")
        program_error = ProgramError(
            str(error.get("type"))[:_MAX_ERROR_TYPE_CHARS],
            str(error.get("message"))[:MAX_MESSAGE_CHARS],
            line if isinstance(line, int) and not isinstance(line, bool) else None)
    try:
        duration_ms = float(message.get("duration_ms") or 0.0)
    except (TypeError, ValueError):
        raise BadResult("duration_ms must be a number") from None
    if not math.isfinite(duration_ms) or not 0.0 <= duration_ms <= elapsed_ms:
        duration_ms = elapsed_ms
    ans = None
    if len(stdout) > max_output_chars or len(stderr) > max_output_chars:
        stdout, stderr = stdout[:max_output_chars], stderr[:max_output_chars]
        program_error = ProgramError("OutputLimitExceeded",
                                     f"the program printed more than {max_output_chars} characters")
    elif program_error is None:
        ans = sanitize_answer(message.get("ans"))
        if normalize is not None:
            ans = sanitize_answer(normalize(ans))
    return RunResult(ans=ans, stdout=stdout, stderr=stderr, error=program_error,
                     duration_ms=duration_ms)


class _Run:
    """The host's ends of one run's pipes."""

    def __init__(self, run_id: int, request_w: int, result_r: int, max_frame_bytes: int) -> None:
        self.id = run_id
        self.request_w = request_w
        self.reader = protocol.Reader(result_r, max_frame_bytes)

    def close(self) -> None:
        for fd in (self.request_w, self.reader.fd):
            try:
                os.close(fd)
            except OSError:
                pass


class ControlError(RuntimeError):
    """The warm parent did not answer on its control socket as it must."""


class WarmProcess:
    """One warm parent (inside bubblewrap when the plan says so), its control socket, and the
    spare run it has started for the next program.

    The host talks to each run over that run's own pipes: it writes the program, answers the
    run's host calls, reads its result, and then has the warm parent kill the run, whatever
    the run sent. The warm parent only starts, kills and reaps runs (see app.sandbox.warm)."""

    def __init__(self, profile: str, plan: isolation.Plan, read_roots: list[str],
                 limits: dict[str, Any], *, normalize: Callable[[Any], Any] | None = None,
                 max_frame_bytes: int = protocol.MAX_FRAME_BYTES) -> None:
        self.profile = profile
        self.plan = plan
        self.read_roots = read_roots
        self.limits = limits
        self.normalize = normalize
        self.max_frame_bytes = max_frame_bytes
        self.proc: subprocess.Popen | None = None
        self.ready: dict[str, Any] = {}
        self._control: socket.socket | None = None
        self._ids = itertools.count(1)
        self._spare: _Run | None = None
        self._expected: list[tuple[str, int]] = []  # replies the warm parent still owes

    # --- control channel ------------------------------------------------------------------
    def _send(self, message: dict[str, Any], fds: tuple[int, ...] = ()) -> None:
        assert self._control is not None
        data = json.dumps(message, separators=(",", ":")).encode()
        if fds:
            socket.send_fds(self._control, [data], list(fds))
        else:
            self._control.send(data)

    def _recv(self, timeout_s: float) -> dict[str, Any]:
        assert self._control is not None
        self._control.settimeout(timeout_s)
        try:
            data = self._control.recv(_CONTROL_BYTES)
        except TimeoutError:
            raise ControlError("the warm parent did not answer in time") from None
        except OSError as exc:
            raise ControlError(f"the warm parent's control socket failed ({exc})") from None
        if not data:
            raise ControlError("the warm parent exited")
        try:
            message = json.loads(data)
        except ValueError:
            raise ControlError("the warm parent sent a bad control message") from None
        if not isinstance(message, dict):
            raise ControlError("the warm parent sent a bad control message")
        return message

    def _expect(self, op: str, run_id: int) -> dict[str, Any]:
        """Read the replies owed up to and including (op, run_id), in order."""
        while self._expected:
            want = self._expected.pop(0)
            message = self._recv(_CONTROL_TIMEOUT_S)
            if (message.get("op"), message.get("id")) != want:
                raise ControlError(f"the warm parent answered {message.get('op')!r} for {want}")
            if want == (op, run_id):
                return message
        raise ControlError(f"no reply {op!r} is owed for run {run_id}")

    def _settle(self) -> None:
        if self._expected:
            self._expect(*self._expected[-1])

    # --- lifecycle ------------------------------------------------------------------------
    def start(self) -> None:
        host_end, sandbox_end = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        try:
            self.proc = subprocess.Popen(self.plan.argv, stdin=sandbox_end,
                                         stdout=subprocess.DEVNULL, env=self.plan.env,
                                         close_fds=True, start_new_session=True)
        finally:
            sandbox_end.close()
        self._control = host_end
        self._send({"op": "init", "profile": self.profile, "read_roots": self.read_roots,
                    "drop_uid": self.plan.drop_uid, **self.limits})
        try:
            self.ready = self._recv(_START_TIMEOUT_S)
            if self.ready.get("op") != "ready":
                raise ControlError(f"the warm parent sent {self.ready.get('op')!r} first")
            self._spawn()
            self._settle()
        except ControlError as exc:
            self.kill()
            raise SandboxUnavailable(f"the sandbox's warm parent did not start: {exc}") from None

    def _spawn(self) -> None:
        """Have the warm parent start the next run: pipes made here, their run ends sent over."""
        request_r, request_w = os.pipe()
        result_r, result_w = os.pipe()
        run_id = next(self._ids)
        try:
            self._send({"op": "spawn", "id": run_id}, (request_r, result_w))
        except OSError as exc:
            for fd in (request_r, request_w, result_r, result_w):
                os.close(fd)
            raise ControlError(f"the warm parent's control socket failed ({exc})") from None
        os.close(request_r)
        os.close(result_w)
        self._expected.append(("spawned", run_id))
        self._spare = _Run(run_id, request_w, result_r, self.max_frame_bytes)

    def _end(self, run: _Run, *, wait: bool) -> tuple[int | None, bool]:
        """Have the warm parent kill and reap ``run``; with ``wait``, its wait status and
        whether it was still running."""
        run.close()
        self._send({"op": "end", "id": run.id})
        self._expected.append(("ended", run.id))
        if not wait:
            return None, False
        reply = self._expect("ended", run.id)
        status = reply.get("status")
        return (status if isinstance(status, int) else None), bool(reply.get("killed"))

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def run(self, request: dict[str, Any], handler: HostHandler | None) -> RunResult:
        started = time.perf_counter()
        try:
            self._settle()
            run, self._spare = self._spare, None
            if run is None:
                self._spawn()
                self._settle()
                run, self._spare = self._spare, None
            assert run is not None
            result = self._drive(run, request, handler, started)
            if self._spare is None:
                self._spawn()  # the next run starts while the caller reads this result
            return result
        except (ControlError, OSError) as exc:
            self.kill()
            return _failure("SandboxError", f"the sandbox process failed ({exc}); it was restarted",
                            started)

    def _drive(self, run: _Run, request: dict[str, Any], handler: HostHandler | None,
               started: float) -> RunResult:
        deadline = time.monotonic() + float(request["timeout_s"])
        calls = 0
        try:
            protocol.send(run.request_w, request)
            while True:
                message = run.reader.recv(deadline)
                op = message.get("op")
                if op == "result":
                    elapsed_ms = (time.perf_counter() - started) * 1e3
                    # whatever it sent and whatever it still does: the warm parent kills and
                    # reaps this run before it forks the next one, which it does right away
                    run.close()
                    self._spawn()
                    try:
                        return parse_result(message, elapsed_ms=elapsed_ms,
                                            normalize=self.normalize,
                                            max_output_chars=int(self.limits["max_output_chars"]))
                    except (BadResult, RecursionError, MemoryError) as exc:
                        return _failure("SandboxError",
                                        f"the program's process sent a bad result ({exc})", started)
                if op != "call":
                    raise BadResult(f"an unknown frame {op!r}")
                calls += 1
                if calls > MAX_HOST_CALLS:
                    self._end(run, wait=True)
                    return _failure("HostCallLimit", f"the program made more than "
                                    f"{MAX_HOST_CALLS} host calls", started)
                waited = time.monotonic()
                protocol.send(run.request_w, _answer_call(handler, message))
                deadline += time.monotonic() - waited
        except protocol.FrameTimeout:
            self._end(run, wait=True)
            return _failure("Timeout", f"the program did not finish within "
                            f"{float(request['timeout_s']):g} s and was stopped", started)
        except BrokenPipeError:
            return _ended(self._end(run, wait=True), started)
        except protocol.ProtocolError as exc:
            status = self._end(run, wait=True)
            if str(exc) == "pipe closed":
                return _ended(status, started)
            return _failure("SandboxError", f"the program's process sent a bad result ({exc})",
                            started)
        except (BadResult, RecursionError, MemoryError) as exc:
            self._end(run, wait=True)
            return _failure("SandboxError", f"the program's process sent a bad result ({exc})",
                            started)

    def kill(self) -> None:
        if self._spare is not None:
            self._spare.close()
            self._spare = None
        if self._control is not None:
            self._control.close()
            self._control = None
        self._expected.clear()
        if self.proc is None:
            return
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                self.proc.kill()
        self.proc.wait()

    def close(self) -> None:
        if self.alive and self._control is not None:
            try:
                self._send({"op": "exit"})
                self.proc.wait(timeout=2)
            except (OSError, subprocess.TimeoutExpired):
                pass
        self.kill()


def _answer_call(handler: HostHandler | None, message: dict[str, Any]) -> dict[str, Any]:
    name = message.get("name")
    if handler is None:
        return {"op": "reply", "error": f"no host handler for {name!r}"}
    try:
        value = handler(str(name), list(message.get("args") or []), dict(message.get("kwargs") or {}))
        protocol.encode({"value": value})  # fail here, not in the warm parent, when not JSON
        return {"op": "reply", "value": value}
    except Exception as exc:  # noqa: BLE001 - the program sees the error, the host goes on
        return {"op": "reply", "error": f"{type(exc).__name__}: {exc}"}


class Sandbox:
    """Runs programs in fresh forks of ``workers`` warm parents, from any number of threads.

    >>> with Sandbox(workers=1) as pool:
    ...     pool.run("ans = 6 * 7").ans
    42.0
    """

    def __init__(
        self,
        profile: str | Profile = "app.sandbox.profiles:MATH",
        *,
        workers: int = 2,
        timeout_s: float = 5.0,
        memory_mb: int = 512,
        max_output_chars: int = 65_536,
        max_timeout_s: float = 60.0,
        isolation_mode: str = "auto",
        host_handler: HostHandler | None = None,
    ) -> None:
        self.profile_spec = profile_spec(profile)
        self.metrics_name = self.profile_spec.rpartition(":")[2].lower()  # math_lite, tabletop, ...
        self.workers = max(1, int(workers))
        self.timeout_s = timeout_s
        self.memory_mb = memory_mb
        self.max_output_chars = max_output_chars
        self.max_timeout_s = max(max_timeout_s, timeout_s)
        self.isolation_mode = isolation_mode
        self.host_handler = host_handler
        self._lock = threading.Lock()
        self._idle: queue.Queue[WarmProcess] = queue.Queue()
        self._all: list[WarmProcess] = []
        self._started = False
        self._closed = False
        # bwrap --die-with-parent follows the thread that spawned it, so one long-lived thread
        # spawns every warm parent
        self._spawner: ThreadPoolExecutor | None = None

    # --- lifecycle ------------------------------------------------------------------------
    def start(self) -> "Sandbox":
        with self._lock:
            if self._started:
                return self
            if self._closed:
                raise SandboxUnavailable("the sandbox pool was shut down")
            profile = load_profile(self.profile_spec)
            self._normalize = profile.normalize
            self.plan = isolation.plan(self.isolation_mode, profile.read_paths)
            if self.plan.mode == "process":
                # Without bubblewrap a run sees this host's /proc: as its uid it could read
                # this process's memory there, unless the process is not dumpable.
                isolation.make_undumpable()
            self._read_roots = isolation.read_roots(profile.read_paths)
            self._memory_mb = profile.memory_mb or self.memory_mb
            self._spawner = ThreadPoolExecutor(1, thread_name_prefix="sandbox-spawn")
            futures = [self._spawner.submit(self._spawn) for _ in range(self.workers)]
            for future in futures:
                proc = future.result()
                self._all.append(proc)
                self._idle.put(proc)
            self._started = True
        return self

    def _spawn(self) -> WarmProcess:
        limits = {"cpu_limit_s": int(self.max_timeout_s) + 2, "memory_mb": self._memory_mb,
                  "max_output_chars": self.max_output_chars}
        proc = WarmProcess(self.profile_spec, self.plan, self._read_roots, limits,
                           normalize=self._normalize)
        proc.start()
        return proc

    def close(self) -> None:
        with self._lock:
            self._closed = True
            procs, self._all = self._all, []
            for proc in procs:
                proc.close()
            if self._spawner is not None:
                self._spawner.shutdown(wait=True)
            self._started = False

    def __enter__(self) -> "Sandbox":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # --- running --------------------------------------------------------------------------
    def run(
        self,
        code: str,
        *,
        timeout_s: float | None = None,
        context: dict[str, Any] | None = None,
        host_handler: HostHandler | None = None,
    ) -> RunResult:
        """Run one program and return what it did; a failing program is a result, not a raise.

        ``context`` (JSON) reaches the profile's ``make_globals`` and ``collect``;
        ``host_handler`` answers the program's host calls (default: the pool's).
        """
        if not self._started:
            self.start()
        timeout = min(float(timeout_s or self.timeout_s), self.max_timeout_s)
        request = {"op": "run", "code": code, "timeout_s": timeout, "context": context or {}}
        proc = self._idle.get()
        try:
            if not proc.alive:
                proc = self._replace(proc)
            started = time.perf_counter()
            result = proc.run(request, host_handler or self.host_handler)
            # Counted here, in the host: the sandbox's own processes report nothing.
            metrics.record_sandbox_run(self.metrics_name, result.error and result.error.type,
                                       time.perf_counter() - started)
            if not proc.alive:
                proc = self._replace(proc)
            return result
        finally:
            self._idle.put(proc)

    def _replace(self, dead: WarmProcess) -> WarmProcess:
        dead.kill()
        if self._closed or self._spawner is None:
            raise SandboxUnavailable("the sandbox pool was shut down")
        fresh = self._spawner.submit(self._spawn).result()
        with self._lock:
            self._all = [fresh if p is dead else p for p in self._all]
        return fresh

    # --- reporting ------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        """Which isolation is in force, as :func:`app.sandbox.isolation_status` reports it."""
        if not self._started:
            return {"started": False}
        ready = self._all[0].ready if self._all else {}
        bwrap = self.plan.mode == "bubblewrap"
        use_seccomp = bool(ready.get("seccomp"))
        level = ("namespaces+seccomp" if bwrap and use_seccomp else
                 "namespaces" if bwrap else "seccomp" if use_seccomp else "rlimits")
        status = {
            "started": True,
            "level": level,
            "bubblewrap": bwrap,
            "namespaces": list(isolation.NAMESPACES) if bwrap else [],
            "seccomp": use_seccomp,
            # each run in PID and IPC namespaces of its own, killed with all it started at its end
            "per_run_namespaces": bool(ready.get("per_run_namespaces")),
            "read_only_fs": bwrap,
            "rlimits": ["cpu", "address_space", "nproc", "fsize", "core"],
            "audit_hook": True,
            "profile": ready.get("profile"),
            "workers": len(self._all),
            "workers_alive": sum(p.alive for p in self._all),
        }
        if not bwrap and self.isolation_mode == "auto":  # it fell back: say why
            status["bubblewrap_unavailable"] = isolation.bubblewrap_probe().why_not
        return status


class RoutedSandbox:
    """Sends each program to one of several pools, chosen from its source by ``route``.

    Forks cost in proportion to the warm parent's memory, so the math sandbox keeps a light
    pool (stdlib only) for most programs and starts heavier ones (numpy, sympy) when a program
    names them. A program that reaches a module its pool did not preload still runs: the child
    imports it, only slower. Same interface as :class:`Sandbox`; pools start on first use.
    """

    def __init__(self, pools: dict[str, Sandbox], route: Callable[[str], str]) -> None:
        if not pools:
            raise ValueError("RoutedSandbox needs at least one pool")
        self.pools = pools
        self.route = route
        self.default = next(iter(pools))

    @property
    def workers(self) -> int:
        return self.pools[self.default].workers

    @property
    def max_output_chars(self) -> int:
        return self.pools[self.default].max_output_chars

    def start(self) -> "RoutedSandbox":
        self.pools[self.default].start()
        return self

    def run(self, code: str, **kwargs: Any) -> RunResult:
        name = self.route(code)
        return self.pools.get(name, self.pools[self.default]).run(code, **kwargs)

    def close(self) -> None:
        for pool in self.pools.values():
            pool.close()

    def __enter__(self) -> "RoutedSandbox":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def status(self) -> dict[str, Any]:
        started = {name: p.status() for name, p in self.pools.items() if p.status()["started"]}
        if not started:
            return {"started": False}
        first = next(iter(started.values()))
        return {**first, "workers": sum(s["workers"] for s in started.values()),
                "workers_alive": sum(s["workers_alive"] for s in started.values()),
                "pools": {name: name in started for name in self.pools}}


def route_math(code: str) -> str:
    """The lightest math pool that has what ``code`` names preloaded."""
    if "sympy" in code:
        return "sympy"
    if "numpy" in code or any(name in code for name in HEAVY_STDLIB):
        return "numpy"
    return "lite"


def math_sandbox(**kwargs: Any) -> RoutedSandbox:
    """The math sandbox: pools "lite", "numpy" and "sympy", each with ``Sandbox(**kwargs)``.

    >>> with math_sandbox(workers=1) as pool:
    ...     pool.run("ans = 2 + 2").ans
    4.0
    """
    profiles = {"lite": "MATH_LITE", "numpy": "MATH_NUMPY", "sympy": "MATH"}
    return RoutedSandbox({name: Sandbox(f"app.sandbox.profiles:{attr}", **kwargs)
                       for name, attr in profiles.items()}, route_math)
