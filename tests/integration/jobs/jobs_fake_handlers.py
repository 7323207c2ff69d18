"""Job kinds for the worker tests, imported by real `exemplar worker` processes through
EXEMPLAR_WORKER_HANDLER_MODULES=jobs_fake_handlers (this folder on PYTHONPATH)."""

from __future__ import annotations

import os
import struct
import time
import zlib

from app.jobs.registry import JobContext, JobOutput, RetryableJobError, register_handler


def tiny_png() -> bytes:
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    raw = b"\x00\xff\x00\x00"  # one red pixel
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 1, 1, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def _log(ctx: JobContext, event: str) -> None:
    path = ctx.payload.get("log")
    if path:
        # O_APPEND writes of one short line are atomic across processes.
        with open(path, "a") as fh:
            fh.write(f"{event} {ctx.job_id} {ctx.worker_id} {ctx.attempt} {os.getpid()}\n")


@register_handler("sleep")
def run_sleep(ctx: JobContext) -> JobOutput:
    steps = int(ctx.payload.get("steps", 1))
    seconds = float(ctx.payload.get("seconds", 0.0))
    _log(ctx, "start")
    for step in range(steps):
        ctx.raise_if_cancelled()
        time.sleep(seconds / steps)
        ctx.report_progress({"done": step + 1, "total": steps})
    _log(ctx, "end")
    return JobOutput(
        result={"worker_id": ctx.worker_id, "attempt": ctx.attempt, "pid": os.getpid()},
        images={"after": tiny_png()},
    )


@register_handler("stubborn")
def run_stubborn(ctx: JobContext) -> dict:
    """Ignores cancellation: sleeps its full time."""
    _log(ctx, "start")
    time.sleep(float(ctx.payload.get("seconds", 1.0)))
    return {"pid": os.getpid()}


@register_handler("boom")
def run_boom(ctx: JobContext) -> dict:
    raise ValueError(f"boom on attempt {ctx.attempt}")


@register_handler("flaky")
def run_flaky(ctx: JobContext) -> dict:
    if ctx.attempt < int(ctx.payload.get("succeed_on", 2)):
        raise RetryableJobError(f"transient failure on attempt {ctx.attempt}")
    return {"attempt": ctx.attempt}
