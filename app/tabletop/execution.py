"""Running one robot program in the tabletop sandbox: the sandbox, the host-call handler, the run.

Used by the `tabletop` job (app.tabletop.jobs) and augmentation's robot executor
(app.augmentation.adapters.TabletopExecutor). The program runs in a warm sandbox that holds the
PyBullet scene (`app.tabletop.sandbox_profile`); when it calls a child program (parse_obj_name,
fgen, ...), the call comes back over the pipe and `host_calls` answers it through the LLM, so
the sandbox never reaches the network.
"""

from __future__ import annotations

import base64
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from app import telemetry
from app.tabletop.sandbox_profile import ACTION_CALL, IMAGES_KEY, PROGRAM, SPEC

if TYPE_CHECKING:
    from app.config import Settings

# The episode's own clock (run_episode's timeout) excludes LLM time, as does the sandbox's;
# the margin covers scene setup, rendering and the result's trip over the pipe.
SANDBOX_MARGIN_S = 30.0
# CaP's stop rule for child programs; app.tabletop.lmp.clean_completion applies it again.
CHILD_STOPS = ["\n#", "\nobjects = ["]
CHILD_MAX_TOKENS = 384


def make_tabletop_sandbox(settings: Settings) -> Any:
    """Warm tabletop sandboxes (one per job a worker runs at once), started on first use."""
    from app.sandbox import Sandbox

    return Sandbox(
        SPEC,
        workers=max(1, int(settings.worker.concurrency)),
        timeout_s=float(settings.tabletop.timeout_s) + SANDBOX_MARGIN_S,
        isolation_mode=settings.sandbox.isolation,
        max_output_chars=settings.sandbox.max_output_chars,
    )


def host_calls(
    llm: Callable[[], Any],
    *,
    tag: str | None = None,
    on_child_call: Callable[[], None] | None = None,
    on_action: Callable[[int | None], None] | None = None,
    cancelled: Callable[[], bool] | None = None,
) -> Callable[[str, list, dict], str | None]:
    """The handler of an episode's calls to the host: child LLM programs (answered through
    `llm()`, resolved on the first call so that a program without one never starts the LLM)
    and, when asked for, the action reports. A cancelled run gets an error, ending the program."""

    def handle(name: str, args: list, kwargs: dict) -> str | None:
        if cancelled is not None and cancelled():
            raise RuntimeError("the job was cancelled")
        if name == ACTION_CALL and on_action is not None:
            on_action(int(args[0]) if args else None)
            return None
        if name != "child_llm" or len(args) != 2:
            raise ValueError(f"unknown host call {name!r}")
        completion = llm().complete(str(args[1]), role=f"tabletop.{args[0]}", stop=CHILD_STOPS,
                                    max_tokens=CHILD_MAX_TOKENS, tag=tag)
        if on_child_call is not None:
            on_child_call()
        return completion.text

    return handle


@dataclass
class Episode:
    """One robot program's run: the episode's result (success, error, actions, final_poses,
    child calls, ...) and its PNG renders by name."""

    result: dict[str, Any]
    images: dict[str, bytes] = field(default_factory=dict)

    @property
    def error(self) -> dict[str, Any] | None:
        return self.result.get("error")


def run_program(
    pool: Any,
    code: str,
    *,
    scene: dict[str, Any] | None = None,
    task: dict[str, Any] | None = None,
    timeout_s: float,
    max_actions: int,
    host_handler: Callable[[str, list, dict], str | None],
    report_actions: bool = False,
) -> Episode:
    """Run `code` in the tabletop sandbox. When the sandbox itself stops the episode (wall
    clock, memory, a crash of the simulator) the result has ``success: false`` and that error.
    Raises `SandboxUnavailable` when no sandbox could start."""
    context = {"code": code, "scene": scene, "task": task, "timeout_s": timeout_s,
               "max_actions": max_actions, "report_actions": report_actions}
    with telemetry.span("sandbox.run", {"exemplar.sandbox.profile": "tabletop",
                                        "exemplar.sandbox.timeout_s": timeout_s}) as span:
        run = pool.run(PROGRAM, timeout_s=timeout_s + SANDBOX_MARGIN_S, context=context,
                       host_handler=host_handler)
        telemetry.set_attributes(span, {
            "exemplar.sandbox.error": run.error.type if run.error else None,
            "exemplar.sandbox.duration_ms": run.duration_ms})
    if run.error is not None or not isinstance(run.ans, dict):
        error = run.error.as_dict() if run.error is not None else {
            "type": "SandboxError", "message": f"the episode returned {type(run.ans).__name__}",
            "line": None}
        return Episode({"success": False, "error": error, "actions": [], "final_poses": {},
                        "stderr": run.stderr[-2000:]})
    result = dict(run.ans)
    try:  # the run's process is the program's: its answer may be anything JSON
        images = {str(name): base64.b64decode(data, validate=True)
                  for name, data in (result.pop(IMAGES_KEY, None) or {}).items()}
    except (AttributeError, TypeError, ValueError):
        error = {"type": "SandboxError", "message": "the episode returned malformed renders",
                 "line": None}
        return Episode({"success": False, "error": error, "actions": [], "final_poses": {},
                        "stderr": run.stderr[-2000:]})
    result["stdout"] = run.stdout
    result["duration_ms"] = run.duration_ms
    return Episode(result, images)
