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


def extra_buffers_wanted(choice: str | None = None) -> bool:
    choice = (choice or os.environ.get("EXEMPLAR_LLM_EMBEDDED_EXTRA_BUFFERS") or "auto").strip().lower()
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


def _logging_like_the_service() -> None:
    """The server's uvicorn logs through app.logs (EXEMPLAR_LOG_FORMAT, json by default), as the
    API and the workers do, instead of its own plain lines; its access log only at DEBUG."""
    import uvicorn

    from app.logs import configure_logging

    level = os.environ.get("EXEMPLAR_LOG_LEVEL", "INFO")
    configure_logging(os.environ.get("EXEMPLAR_LOG_FORMAT", "json"), level)
    run = uvicorn.run

    def run_with_our_logging(app, **kwargs):
        kwargs.update(log_config=None, log_level=level.lower())
        return run(app, **kwargs)

    uvicorn.run = run_with_our_logging


def main() -> None:
    parent = os.environ.get("EXEMPLAR_LLM_PARENT_PID", "")
    if parent.isdigit() and int(parent) == os.getppid():
        exit_with_parent(int(parent))
    if not extra_buffers_wanted():
        _without_extra_buffers()
    _logging_like_the_service()
    from llama_cpp.server.__main__ import main as serve

    sys.argv[0] = "llama_cpp.server"
    serve()


if __name__ == "__main__":
    main()
