"""Runs untrusted, LLM-written Python in separate, limited processes: a set of warm parents.

A program is assumed to own its process (docs/security.md): each run is PID 1 of its own PID
and IPC namespace, started by a warm parent that never sees client data, and killed with all it
started when its result arrives or its time is up; the host talks to the run over the run's
own pipes and trusts nothing it reads beyond a bounded, checked frame.

Untrusted code never runs in the calling process. :class:`Sandbox` keeps ``workers`` warm
parents, each inside bubblewrap when it works here (new user/pid/net/ipc/uts namespaces, no
capabilities, a read-only root with only the Python install and ``app/``), with its profile's
modules already imported; after its profile's ``setup()`` it drops every capability and
installs a seccomp filter (no exec, sockets, file writes, mounts, tracing, ...). For every
program it forks a fresh child (ahead of time, so the fork is off the request's path), which
inherits the parent's rlimits (address space, no file writes, no core dumps), sets its own
(CPU time, no new processes or threads), adds its own
filter (no fork, no limit changes, signals only to itself), turns on an audit hook (files
outside the Python install, os.system/exec/kill, sockets, ctypes), and runs the program with
restricted builtins (an import allow-list, no ``open``, no dunder escapes) under a wall-clock
timeout, with bounded stdout/stderr. :func:`isolation_status` says what is in force.

Running a math (PoT) program::

    from app.sandbox import Sandbox
    with Sandbox(workers=1) as pool:          # profile "app.sandbox.profiles:MATH"
        result = host.run("import math\\nans = math.sqrt(16)", timeout_s=5)
        assert result.ans == 4.0 and result.error is None
        bad = host.run("x = 1\\ny = x / 0")
        assert (bad.error.type, bad.error.line) == ("ZeroDivisionError", 2)

Reusing it for other programs (robot code) takes a :class:`Profile`, defined at module level
in a module under ``app/`` (the sandbox mounts only ``app/`` and the Python install, and the
warm parent imports the profile again inside it), named as ``"package.module:NAME"``:

- ``preload``: modules the warm parent imports once (``("numpy", "pybullet")``);
- ``setup()``: runs once in the warm parent after the preload, returns ``state`` (a scene);
- ``make_globals(state, context, host)``: runs in each child before the program (already
  under the rlimits and seccomp filter: no file writes, no forks) and returns the globals it
  sees; ``context`` is the JSON ``host.run(..., context=...)`` passed, and
  ``host.call(name, *args, **kwargs)`` sends a request over the pipe to the host process, whose
  ``host_handler(name, args, kwargs)`` answers it with JSON (the sandbox has no network; the
  host makes the LLM call). Waiting for the host does not count against the timeout;
- ``collect(globals, state, context)``: after the program, returns its JSON answer;
- ``allowed_imports``, ``allow_threads``, ``read_paths`` (extra read-only mounts), ``memory_mb``.

``app/sandbox/example_profile.py`` is such a profile; this runs as is::

    from app.sandbox import Sandbox

    def answer(name, args, kwargs):              # runs in the host; may call the LLM
        assert name == "parse_obj_name"
        return args[0].upper()

    with Sandbox("app.sandbox.example_profile:ROBOT_EXAMPLE", workers=1,
                     host_handler=answer) as pool:
        r = host.run("ret_val = [parse_obj_name(o) for o in objects], table",
                     context={"objects": ["red block"]})
        assert r.ans == [["RED BLOCK"], "wooden"]

The pool is thread-safe (each call takes an idle warm parent, blocking while all are busy), so
FastAPI's sync routes call ``host.run`` directly; it starts lazily on first use (or with
``start()``) and ``close()`` shuts every warm parent down. :func:`math_sandbox` (what
POST /v1/execute uses) routes each program to a light stdlib-only pool, or to one with numpy or
sympy (or the less common standard modules) preloaded when the program names them. A warm
parent that dies (a child killed it, or it stopped answering) is replaced and the program
reports ``SandboxError``.

Speed. A child costs the fork (copying the parent's page tables), one copy of every page it or
the parent writes to while both live (about 2 us a page here), and its exit. So the warm
parent is kept small (started without ``site``; typing, dataclasses and ast stay out of its
import graph), forks with libc's ``fork`` (no interpreter at-fork hooks to run in each child),
rehearses a child's whole path before its first fork (code that has run is warmed up and
specialised, so children do not write to it), and relays frames without re-encoding them.
``bench/sandbox.py`` prints programs/s and overhead against in-process ``exec``.
"""

from __future__ import annotations

from app.sandbox.profiles import MATH, Profile

TYPE_CHECKING = False  # typing stays out of the warm parent (see app.sandbox.profiles)
if TYPE_CHECKING:
    from typing import Any

    from app.sandbox.host import RoutedSandbox, Sandbox

__all__ = [
    "HostHandler", "MATH", "Profile", "ProgramError", "RoutedSandbox", "RunResult", "Sandbox",
    "SandboxUnavailable", "isolation_status", "math_sandbox",
]
_FROM_HOST = {"HostHandler", "ProgramError", "RoutedSandbox", "RunResult", "Sandbox",
              "SandboxUnavailable", "math_sandbox"}


def __getattr__(name: str) -> Any:
    # The pool (threads, subprocess) is imported on first use: the warm parent, which imports
    # this package too, must not, since every import with an at-fork hook (threading's) makes
    # each fork touch more memory.
    if name in _FROM_HOST:
        from app.sandbox import host

        return getattr(host, name)
    raise AttributeError(f"module 'app.sandbox' has no attribute {name!r}")


def isolation_status(sandbox: Sandbox | RoutedSandbox | None = None) -> dict[str, Any]:
    """What isolation the sandbox gives here, for /readyz.

    With a started ``sandbox`` it reports what that pool's warm parents achieved; otherwise what a
    pool would get (probing bubblewrap once), with ``"started": False``.
    """
    from app.sandbox import isolation, seccomp

    if sandbox is not None and sandbox.status().get("started"):
        return {"ok": True, **sandbox.status()}
    probe = isolation.bubblewrap_probe()
    bwrap = probe.path is not None
    use_seccomp = seccomp.seccomp_supported()
    level = ("namespaces+seccomp" if bwrap and use_seccomp else "namespaces" if bwrap
             else "seccomp" if use_seccomp else "rlimits")
    status = {"ok": True, "started": False, "level": level, "bubblewrap": bwrap,
              "namespaces": list(isolation.NAMESPACES) if bwrap else [], "seccomp": use_seccomp}
    if not bwrap:
        status["bubblewrap_unavailable"] = probe.why_not
    return status
