"""The host side: a thread-safe pool of warm parents, each running one program at a time."""

from __future__ import annotations

import os
import queue
import signal
import subprocess
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, Callable

from app import metrics
from app.sandbox import isolation, protocol
from app.sandbox.profiles import HEAVY_STDLIB, Profile, load_profile, profile_spec

#: host_handler(name, args, kwargs) -> a JSON-able value; raising sends the error text back
HostHandler = Callable[[str, list, dict], Any]

_START_TIMEOUT_S = 120.0
_GRACE_S = 5.0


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


def _result(message: dict[str, Any]) -> RunResult:
    """The result frame as the program's process sent it (the warm parent passes it on
    unchanged): any shape that is not a result's is reported, never raised."""
    error = message.get("error")
    stdout, stderr = message.get("stdout") or "", message.get("stderr") or ""
    try:
        duration_ms = float(message.get("duration_ms") or 0.0)
        if not isinstance(stdout, str) or not isinstance(stderr, str):
            raise TypeError("stdout and stderr must be text")
        if error is not None:
            line = error.get("line")
            error = ProgramError(str(error.get("type")), str(error.get("message")),
                                 line if isinstance(line, int) else None)
    except (AttributeError, TypeError, ValueError) as exc:
        return RunResult(None, "", ProgramError("SandboxError",
                                                f"the program's process sent a bad result ({exc})"),
                         0.0)
    return RunResult(ans=message.get("ans"), stdout=stdout, stderr=stderr, error=error,
                     duration_ms=duration_ms)


def _failure(type_: str, message: str, started: float) -> RunResult:
    return RunResult(None, "", ProgramError(type_, message), (time.perf_counter() - started) * 1e3)


class WarmProcess:
    """One warm parent (inside bubblewrap when the plan says so) and its two pipes."""

    def __init__(self, profile: str, plan: isolation.Plan, read_roots: list[str],
                 limits: dict[str, Any]) -> None:
        self.profile = profile
        self.plan = plan
        self.read_roots = read_roots
        self.limits = limits
        self.proc: subprocess.Popen | None = None
        self.ready: dict[str, Any] = {}

    def start(self) -> None:
        self.proc = subprocess.Popen(self.plan.argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     env=self.plan.env, close_fds=True, start_new_session=True,
                                     bufsize=0)
        self._out = self.proc.stdin.fileno()
        self._in = protocol.Reader(self.proc.stdout.fileno())
        protocol.send(self._out, {"op": "init", "profile": self.profile,
                                  "read_roots": self.read_roots, "drop_uid": self.plan.drop_uid,
                                  **self.limits})
        try:
            self.ready = self._in.recv(time.monotonic() + _START_TIMEOUT_S)
        except (protocol.ProtocolError, protocol.FrameTimeout) as exc:
            self.kill()
            raise SandboxUnavailable(f"the sandbox's warm parent did not start: {exc}") from None

    @property
    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def run(self, request: dict[str, Any], handler: HostHandler | None) -> RunResult:
        started = time.perf_counter()
        deadline = time.monotonic() + float(request["timeout_s"]) + _GRACE_S
        try:
            protocol.send(self._out, request)
            while True:
                message = self._in.recv(deadline)
                if message.get("op") == "result":
                    return _result(message)
                if message.get("op") != "call":
                    raise protocol.ProtocolError(f"unexpected frame {message.get('op')!r}")
                waited = time.monotonic()
                protocol.send(self._out, _answer_call(handler, message))
                deadline += time.monotonic() - waited
        except protocol.FrameTimeout:
            self.kill()
            return _failure("Timeout", "the sandbox did not answer in time and was restarted",
                            started)
        except (protocol.ProtocolError, OSError) as exc:
            self.kill()
            return _failure("SandboxError", f"the sandbox process failed ({exc}); it was restarted",
                            started)

    def kill(self) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                self.proc.kill()
        self.proc.wait()
        for pipe in (self.proc.stdin, self.proc.stdout):
            try:
                pipe.close()
            except OSError:
                pass

    def close(self) -> None:
        if self.alive:
            try:
                protocol.send(self._out, {"op": "exit"})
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


class SandboxPool:
    """Runs programs in fresh forks of ``workers`` warm parents, from any number of threads.

    >>> with SandboxPool(workers=1) as pool:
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
    def start(self) -> "SandboxPool":
        with self._lock:
            if self._started:
                return self
            if self._closed:
                raise SandboxUnavailable("the sandbox pool was shut down")
            profile = load_profile(self.profile_spec)
            self.plan = isolation.plan(self.isolation_mode, profile.read_paths)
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
        proc = WarmProcess(self.profile_spec, self.plan, self._read_roots, limits)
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

    def __enter__(self) -> "SandboxPool":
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


class RoutedPool:
    """Sends each program to one of several pools, chosen from its source by ``route``.

    Forks cost in proportion to the warm parent's memory, so the math sandbox keeps a light
    pool (stdlib only) for most programs and starts heavier ones (numpy, sympy) when a program
    names them. A program that reaches a module its pool did not preload still runs: the child
    imports it, only slower. Same interface as :class:`SandboxPool`; pools start on first use.
    """

    def __init__(self, pools: dict[str, SandboxPool], route: Callable[[str], str]) -> None:
        if not pools:
            raise ValueError("RoutedPool needs at least one pool")
        self.pools = pools
        self.route = route
        self.default = next(iter(pools))

    @property
    def workers(self) -> int:
        return self.pools[self.default].workers

    @property
    def max_output_chars(self) -> int:
        return self.pools[self.default].max_output_chars

    def start(self) -> "RoutedPool":
        self.pools[self.default].start()
        return self

    def run(self, code: str, **kwargs: Any) -> RunResult:
        name = self.route(code)
        return self.pools.get(name, self.pools[self.default]).run(code, **kwargs)

    def close(self) -> None:
        for pool in self.pools.values():
            pool.close()

    def __enter__(self) -> "RoutedPool":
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


def math_pool(**kwargs: Any) -> RoutedPool:
    """The math sandbox: pools "lite", "numpy" and "sympy", each with ``SandboxPool(**kwargs)``.

    >>> with math_pool(workers=1) as pool:
    ...     pool.run("ans = 2 + 2").ans
    4.0
    """
    profiles = {"lite": "MATH_LITE", "numpy": "MATH_NUMPY", "sympy": "MATH"}
    return RoutedPool({name: SandboxPool(f"app.sandbox.profiles:{attr}", **kwargs)
                       for name, attr in profiles.items()}, route_math)
