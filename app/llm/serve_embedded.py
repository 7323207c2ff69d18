"""Launcher of the embedded server: `python -m app.llm.serve_embedded <llama_cpp.server flags>`.

It is llama-cpp-python's own server (`python -m llama_cpp.server`) with one thing its flags do
not reach: llama.cpp's "extra buffer types" (weight repacking, and the AMX kernels on CPUs that
advertise AMX). A llama.cpp built with -march=native on a CPU that lists `amx_tile` compiles
AMX kernels; where the hypervisor does not enable AMX state, the first matrix product dies with
SIGILL ("Illegal instruction", exit 132). So when /proc/cpuinfo lists AMX, or when
EXEMPLAR_LLM_EMBEDDED_EXTRA_BUFFERS=off, the model is loaded without extra buffer types.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path


def cpu_advertises_amx() -> bool:
    try:
        text = Path("/proc/cpuinfo").read_text(encoding="ascii", errors="ignore")
    except OSError:
        return False
    return any(line.startswith("flags") and " amx_tile" in line for line in text.splitlines())


def extra_buffers_wanted(choice: str) -> bool:
    """EXEMPLAR_LLM_EMBEDDED_EXTRA_BUFFERS: on, off, or auto (off where the CPU lists AMX)."""
    choice = choice.strip().lower()
    if choice in ("on", "true", "1"):
        return True
    if choice in ("off", "false", "0"):
        return False
    return not cpu_advertises_amx()


def _without_extra_buffers() -> None:
    import llama_cpp.llama_cpp as lib

    default_params = lib.llama_model_default_params

    def params():
        p = default_params()
        p.use_extra_bufts = False
        return p

    lib.llama_model_default_params = params


def exit_with_parent(parent_pid: int, poll_s: float = 1.0) -> None:
    """Exit once the process that started this server is gone (it was re-parented)."""
    import threading
    import time

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(poll_s)
        os._exit(0)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _logging_like_the_service(log_format: str, log_level: str) -> None:
    """The server's uvicorn logs through app.logs (EXEMPLAR_LOG_FORMAT, json by default), as the
    API and the workers do, instead of its own plain lines; its access log only at DEBUG."""
    import uvicorn

    from app.logs import configure_logging

    configure_logging(log_format, log_level)
    run = uvicorn.run

    def run_with_our_logging(app, **kwargs):
        # No log_level: uvicorn would set its access logger to it (app.logs keeps it at DEBUG).
        kwargs.update(log_config=None)
        return run(app, **kwargs)

    uvicorn.run = run_with_our_logging
    _native_logs_through_logging()


_NATIVE_CALLBACK = None  # kept referenced: llama.cpp calls it for the life of the process


def _native_logs_through_logging() -> None:
    """llama.cpp's own messages (model loading, cache set-up), which llama-cpp-python prints on
    stderr as they come, as records of the `llama_cpp.native` logger: errors and warnings at
    their level, the rest at DEBUG. The levels are ggml's current enum (NONE 0, DEBUG 1, INFO 2,
    WARN 3, ERROR 4, CONT 5); llama-cpp-python's own table is one step off, which is why its
    quiet mode still printed a warning and no error. A warning llama.cpp gives on every start
    of this model (its attention cache layout) says nothing to act on: DEBUG too."""
    global _NATIVE_CALLBACK
    import ctypes
    import logging

    import llama_cpp
    import llama_cpp._logger  # noqa: F401 - installs its callback at import; ours replaces it

    log = logging.getLogger("llama_cpp.native")
    levels = {3: logging.WARNING, 4: logging.ERROR}
    routine = ("using full-size SWA cache",)
    pending: list[str] = []

    @llama_cpp.llama_log_callback
    def forward(level: int, text: bytes, _user_data: ctypes.c_void_p) -> None:
        pending.append(text.decode("utf-8", "replace"))
        if not pending[-1].endswith("\n"):
            return  # a line in pieces (GGML_LOG_LEVEL_CONT): wait for its end
        lines = "".join(pending).splitlines()
        pending.clear()
        for line in lines:
            if line.strip():
                known = any(r in line for r in routine)
                log.log(logging.DEBUG if known else levels.get(level, logging.DEBUG), line.rstrip())

    _NATIVE_CALLBACK = forward
    llama_cpp.llama_log_set(forward, ctypes.c_void_p(0))


def main() -> None:
    from app.config import get_settings

    # Not a setting: the parent's pid, set by `EmbeddedServer.start()` for this process only.
    parent = os.environ.get("EXEMPLAR_LLM_PARENT_PID", "")
    if parent.isdigit() and int(parent) == os.getppid():
        exit_with_parent(int(parent))
    # The settings as the parent passed them on (its environment, `EmbeddedServer.environment()`).
    settings = get_settings()
    if not extra_buffers_wanted(settings.llm.embedded_extra_buffers):
        _without_extra_buffers()
    _logging_like_the_service(settings.server.log_format, settings.server.log_level)
    from llama_cpp.server.__main__ import main as serve

    sys.argv[0] = "llama_cpp.server"
    serve()


if __name__ == "__main__":
    main()
