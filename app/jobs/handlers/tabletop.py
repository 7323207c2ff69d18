"""Job kind `tabletop`: run one robot program in the simulator, inside the sandbox.

Payload (what POST /v1/execute enqueues): ``{"code", "scene" | "task", "timeout_s",
"max_actions"}``. The episode runs in the sandbox pool of this worker process (profile
`app.jobs.handlers.tabletop_profile:TABLETOP`); a child program's LLM call comes back over the
pipe and is answered here, through the configured LLM, so the sandbox never reaches the network.

Result: what `app.tabletop.runner.run_episode` returns (success against the task's check when a
task was given, error with type, message and line, the robot actions, final object poses, child
calls), minus the PNG renders, which are stored with the job (`GET /v1/jobs/{id}/images/{name}`).
When the sandbox itself stops the episode (wall clock, memory, a crash of the simulator) the
result has ``success: false`` and that error.

Progress: ``{stage, child_calls, actions_started}``, updated at every child call and robot
action. Cancellation is checked before the episode, at every child call and robot action (the
host answers the sandbox with an error, which ends the program) and after the episode; a
program that computes for long without acting runs on until its timeout.
"""

from __future__ import annotations

import atexit
import base64
import logging
import threading
from typing import Any

from app.jobs.handlers.tabletop_profile import ACTION_CALL, IMAGES_KEY, PROGRAM, SPEC
from app.jobs.registry import JobContext, JobOutput, RetryableJobError

log = logging.getLogger("exemplar.jobs.tabletop")

# The episode's own clock (run_episode's timeout) excludes LLM time, as does the sandbox's;
# the margin covers scene setup, rendering and the result's trip over the pipe.
SANDBOX_MARGIN_S = 30.0
# CaP's stop rule for child programs; app.tabletop.lmp.clean_completion applies it again.
CHILD_STOPS = ["\n#", "\nobjects = ["]
CHILD_MAX_TOKENS = 384

_lock = threading.Lock()
_pool: Any = None
_llm: Any = None


def _settings() -> Any:
    from app.config import get_settings

    return get_settings()


def sandbox_pool() -> Any:
    """This process's pool of warm tabletop sandboxes, started on first use."""
    global _pool
    with _lock:
        if _pool is None:
            from app.sandbox import SandboxPool

            settings = _settings()
            _pool = SandboxPool(
                SPEC,
                workers=max(1, int(getattr(settings, "worker_concurrency", 1))),
                timeout_s=float(settings.tabletop_timeout_s) + SANDBOX_MARGIN_S,
                isolation_mode=getattr(settings, "sandbox_isolation", "auto"),
                max_output_chars=getattr(settings, "sandbox_max_output_chars", 65_536),
            )
            atexit.register(_pool.close)
        return _pool


def child_llm() -> Any:
    """This process's LLM for child programs (the embedded model unless one is configured),
    started on the first child call so that programs without one never pay for it."""
    global _llm
    with _lock:
        if _llm is None:
            from app.llm import LLMProvider
            from app.store.db import make_engine, make_sessionmaker

            settings = _settings()
            engine = make_engine(settings.database_url)
            _llm = LLMProvider(settings, session_factory=make_sessionmaker(engine))
            atexit.register(_llm.close)
    return _llm.get()


def _answer_host_calls(ctx: JobContext, counts: dict[str, int]):
    def handle(name: str, args: list, kwargs: dict) -> str | None:
        if ctx.cancelled:
            raise RuntimeError("the job was cancelled")
        if name == ACTION_CALL:
            counts["actions_started"] = int(args[0]) + 1 if args else counts["actions_started"] + 1
            ctx.report_progress({"stage": "running", **counts})
            return None
        if name != "child_llm" or len(args) != 2:
            raise ValueError(f"unknown host call {name!r}")
        role, prompt = str(args[0]), str(args[1])
        completion = child_llm().complete(
            prompt, role=f"tabletop.{role}", stop=CHILD_STOPS, max_tokens=CHILD_MAX_TOKENS,
            tag=f"job:{ctx.job_id}")
        counts["child_calls"] += 1
        ctx.report_progress({"stage": "running", **counts})
        return completion.text

    return handle


def run_tabletop_job(ctx: JobContext) -> JobOutput:
    payload = ctx.payload
    ctx.raise_if_cancelled()
    counts = {"child_calls": 0, "actions_started": 0}
    ctx.report_progress({"stage": "running", **counts})
    context = {
        "code": payload.get("code", ""),
        "scene": payload.get("scene"),
        "task": payload.get("task"),
        "timeout_s": float(payload.get("timeout_s") or _settings().tabletop_timeout_s),
        "max_actions": int(payload.get("max_actions") or _settings().tabletop_max_actions),
        "report_actions": True,
    }
    from app.sandbox import SandboxUnavailable

    try:
        run = sandbox_pool().run(PROGRAM, timeout_s=context["timeout_s"] + SANDBOX_MARGIN_S,
                                 context=context, host_handler=_answer_host_calls(ctx, counts))
    except SandboxUnavailable as exc:
        raise RetryableJobError(f"the tabletop sandbox could not start: {exc}") from exc
    ctx.raise_if_cancelled()
    if run.error is not None or not isinstance(run.ans, dict):
        error = run.error.as_dict() if run.error is not None else {
            "type": "SandboxError", "message": f"the episode returned {type(run.ans).__name__}",
            "line": None}
        result: dict[str, Any] = {"success": False, "error": error, "actions": [],
                                  "final_poses": {}, "stderr": run.stderr[-2000:]}
        ctx.report_progress({"stage": "done", **counts})
        return JobOutput(result=result)
    result = dict(run.ans)
    images = {name: base64.b64decode(data) for name, data in (result.pop(IMAGES_KEY, None) or {}).items()}
    result["stdout"] = run.stdout
    result["duration_ms"] = run.duration_ms
    ctx.report_progress({"stage": "done", **counts})
    return JobOutput(result=result, images=images)
