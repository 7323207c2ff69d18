"""How a warm parent is started: inside bubblewrap when it works here, else as a plain process.

With bubblewrap the warm parent gets new user, pid, network, IPC, UTS and cgroup namespaces, no
capabilities, and a read-only root holding only the Python install, the ``app`` package and the
system libraries (no /etc, /home, /tmp, no database file). Without it, the children still get
rlimits, no capabilities, seccomp and the audit hook (see :mod:`app.sandbox.runner`).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

APP_DIR = Path(__file__).resolve().parent.parent
PROJECT_ROOT = APP_DIR.parent
NAMESPACES = ("user", "pid", "net", "ipc", "uts", "cgroup")
SANDBOX_UID = 65534
_SYSTEM_PATHS = ("/usr", "/lib", "/lib64", "/lib32", "/bin", "/sbin")
_PASSED_ENV = ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE", "LD_LIBRARY_PATH")


def python_roots() -> list[str]:
    """The folders the sandboxed interpreter needs: its install, the venv, their sys.path."""
    candidates = {sys.prefix, sys.base_prefix, sys.exec_prefix, sys.base_exec_prefix,
                  os.path.dirname(os.path.realpath(sys.executable))}
    installs = {os.path.realpath(p) for p in candidates}
    for entry in sys.path:
        real = os.path.realpath(entry or ".")
        if os.path.isdir(real) and any(real.startswith(i + os.sep) for i in installs):
            candidates.add(real)
    roots = sorted({os.path.realpath(p) for p in candidates if os.path.exists(p)})
    # keep outermost folders only
    return [r for r in roots if not any(r != o and r.startswith(o + os.sep) for o in roots)]


def read_roots(extra: tuple[str, ...] = ()) -> list[str]:
    """Where a sandboxed program's process may read (the audit hook's list)."""
    paths = [str(APP_DIR), *python_roots(), *(p for p in _SYSTEM_PATHS if os.path.exists(p)),
             "/dev/null", "/dev/urandom"]
    paths += [os.path.realpath(p) for p in extra]
    return sorted(set(paths))


def sandbox_env() -> dict[str, str]:
    env = {
        "PATH": "/usr/bin:/bin",
        "LANG": "C.UTF-8",
        "HOME": "/nonexistent",
        "OPENBLAS_NUM_THREADS": "1",
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "PYTHONDONTWRITEBYTECODE": "1",
    }
    env.update({k: os.environ[k] for k in _PASSED_ENV if k in os.environ})
    return env


def import_paths() -> list[str]:
    """The host's import path minus the working directory: where the warm parent, started
    without ``site``, finds the standard library, site-packages and the ``app`` package."""
    paths = [str(PROJECT_ROOT)]
    for entry in sys.path:
        if entry and os.path.isdir(entry) and os.path.realpath(entry) not in map(os.path.realpath, paths):
            paths.append(entry)
    return paths


def python_command() -> list[str]:
    # -S: no site module. Its .pth processing imports a few dozen modules (and an editable
    # install's import hook) that every fork would then copy; the path is given explicitly.
    bootstrap = (f"import sys; sys.path[:] = {import_paths()!r}; "
                 "from app.sandbox.warm import main; main()")
    return [sys.executable, "-I", "-S", "-B", "-c", bootstrap]


def bwrap_command(bwrap: str, extra_paths: tuple[str, ...] = (), *,
                  set_hostname: bool = True) -> list[str]:
    argv = [bwrap, "--unshare-user", "--unshare-pid", "--unshare-net", "--unshare-ipc",
            "--unshare-uts", "--unshare-cgroup-try", "--uid", str(SANDBOX_UID),
            "--gid", str(SANDBOX_UID)]
    if set_hostname:
        argv += ["--hostname", "sandbox"]
    # CAP_SYS_ADMIN (in the sandbox's own user namespace only) lets the warm parent start each
    # run in new PID and IPC namespaces; runs drop it before they read their program.
    argv += ["--disable-userns", "--new-session", "--die-with-parent", "--cap-drop", "ALL",
             "--cap-add", "CAP_SYS_ADMIN"]
    for path in _SYSTEM_PATHS:
        argv += ["--ro-bind-try", path, path]
    argv += ["--ro-bind-try", "/etc/ld.so.cache", "/etc/ld.so.cache"]
    for path in [*python_roots(), *(os.path.realpath(p) for p in extra_paths)]:
        argv += ["--ro-bind", path, path]
    argv += ["--ro-bind", str(APP_DIR), str(APP_DIR)]
    argv += ["--dev", "/dev", "--proc", "/proc", "--remount-ro", "/", "--chdir", "/", "--"]
    return argv


def make_undumpable() -> None:
    """PR_SET_DUMPABLE=0 for this process: no process of its uid without CAP_SYS_PTRACE may
    read its memory (/proc/<pid>/mem), trace it or open its file descriptors."""
    import ctypes

    ctypes.CDLL(None, use_errno=True).prctl(4, 0, 0, 0, 0)


@dataclass(frozen=True)
class Plan:
    """How to start a warm parent, and what isolation that gives."""

    mode: str  # "bubblewrap" | "process"
    argv: list[str]
    env: dict[str, str] = field(default_factory=dict)
    drop_uid: int | None = None


# What bwrap says where a container's defaults stand in its way. A /proc with masked paths makes
# the kernel refuse a fresh procfs to any new user namespace (the container needs a flag); a
# seccomp profile without sethostname (podman's default) only costs the sandbox its own
# hostname, so the probe then tries again without it (the UTS namespace stays).
_PROC_MOUNT_REFUSED = "Can't mount proc"
_HOSTNAME_REFUSED = "Can't set hostname"
CONTAINER_HINT = ("in a container, let it mount a fresh /proc: --security-opt "
                  "systempaths=unconfined (podman also takes the narrower unmask=/proc/*)")


class BwrapProbe(NamedTuple):
    path: str | None  # bwrap, when it can start a sandbox here
    why_not: str  # else why not (bwrap's own message), for /readyz
    set_hostname: bool = True  # whether the sandbox gets its own hostname


_PROBED: list[BwrapProbe] = []


def bubblewrap_probe() -> BwrapProbe:
    """Whether and how bwrap can start a sandbox here (checked once: a definite answer is kept,
    a probe that only ran out of time on a busy machine is not, so the next call tries again
    rather than fall back to weaker isolation for the life of the process)."""
    if _PROBED:
        return _PROBED[0]
    probe, definite = _probe_bubblewrap()
    if definite:
        _PROBED.append(probe)
    return probe


bubblewrap_probe.cache_clear = _PROBED.clear  # type: ignore[attr-defined]  # as lru_cache's


def _probe_bubblewrap() -> tuple[BwrapProbe, bool]:
    bwrap = shutil.which("bwrap")
    if not bwrap:
        return BwrapProbe(None, "bwrap is not installed (apt-get install bubblewrap)"), True
    why = ""
    for set_hostname in (True, False):
        try:
            done = subprocess.run(bwrap_command(bwrap, set_hostname=set_hostname)
                                  + [sys.executable, "-I", "-c", "pass"],
                                  env=sandbox_env(), capture_output=True, timeout=120)
        except subprocess.TimeoutExpired:
            return BwrapProbe(None, "bwrap did not answer within 120 s (a busy machine?)"), False
        except (OSError, subprocess.SubprocessError) as exc:
            return BwrapProbe(None, f"bwrap did not run: {exc}"), True
        if done.returncode == 0:
            return BwrapProbe(bwrap, "", set_hostname), True
        why = done.stderr.decode(errors="replace").strip()[-300:] or f"bwrap exited {done.returncode}"
        if _HOSTNAME_REFUSED not in why:
            break
    if _PROC_MOUNT_REFUSED in why:
        why += f" ({CONTAINER_HINT})"
    return BwrapProbe(None, why), True


def bubblewrap_works() -> str | None:
    """The bwrap path when it can start a sandbox here (checked once), else None."""
    return bubblewrap_probe().path


def plan(mode: str = "auto", extra_paths: tuple[str, ...] = ()) -> Plan:
    """``mode``: "auto" (the strongest available), "bubblewrap" (required) or "process"."""
    if mode not in ("auto", "bubblewrap", "process"):
        raise ValueError(f"sandbox isolation {mode!r}: use auto, bubblewrap or process")
    bwrap = bubblewrap_works() if mode != "process" else None
    if mode == "bubblewrap" and not bwrap:
        raise RuntimeError("sandbox isolation 'bubblewrap' was asked for but bwrap cannot start "
                           f"a sandbox here: {bubblewrap_probe().why_not} (needs user namespaces)")
    if bwrap:
        argv = bwrap_command(bwrap, extra_paths, set_hostname=bubblewrap_probe().set_hostname)
        return Plan("bubblewrap", argv + python_command(), sandbox_env())
    # Without namespaces a non-root host is already unprivileged; a root host keeps its uid
    # (the Python install may sit under /root) and the children drop every capability instead.
    return Plan("process", python_command(), sandbox_env())
