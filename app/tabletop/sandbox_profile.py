"""The sandbox profile of robot programs: the simulator is preloaded in the warm parent, each
episode runs in a forked, locked-down child, and child LLM calls go over the pipe to the host.

The program the sandbox runs is the fixed line `PROGRAM`; the robot code travels as data in the
run's context and is executed by `app.tabletop.runner.run_episode` inside the child, under the
child's rlimits, seccomp filter and audit hook. PNG renders cross the JSON pipe base64-encoded.
With ``context["report_actions"]`` the child also calls the host before every robot action.
"""

from __future__ import annotations

import base64
from typing import Any

from app.sandbox.profiles import Profile

PROGRAM = "ret_val = run_tabletop_episode()"
SPEC = "app.tabletop.sandbox_profile:TABLETOP"
IMAGES_KEY = "images_png_base64"
ACTION_CALL = "robot_action"  # host call made before each action when context["report_actions"]


def _setup() -> dict[str, Any]:
    from app.tabletop import runner
    from app.tabletop.primitives import TabletopAPI

    runner.preload()  # builds the scene, reads the prompts, renders once: children inherit it
    return {"run_episode": runner.run_episode,
            "count_action": getattr(TabletopAPI, "_count_action", None)}


def _globals(state: dict[str, Any], context: dict[str, Any], host: Any) -> dict[str, Any]:
    run_episode = state["run_episode"]
    kwargs: dict[str, Any] = {
        "scene": context.get("scene"),
        "task": context.get("task"),
        "timeout_s": float(context.get("timeout_s") or 60.0),
        "max_actions": int(context.get("max_actions") or 200),
        "child_llm": lambda role, prompt: host.call("child_llm", role, prompt),
    }
    code = str(context.get("code", ""))
    if context.get("report_actions") and state.get("count_action") is not None:
        _report_actions(state["count_action"], host)

    def run_tabletop_episode() -> dict[str, Any]:
        episode = dict(run_episode(code, **kwargs))
        images = episode.pop("images", None) or {}
        episode = _plain(episode)
        episode[IMAGES_KEY] = {str(k): base64.b64encode(bytes(v)).decode() for k, v in images.items()}
        return episode

    return {"run_tabletop_episode": run_tabletop_episode}


def _report_actions(count_action: Any, host: Any) -> None:
    """Before each robot action, tell the host how many were done (its progress, and the point
    where a cancelled job stops: the host answers with an error). Patches this forked child's
    copy of the class only."""
    from app.tabletop.primitives import TabletopAPI

    def count_and_report(api: Any) -> None:
        count_action(api)
        host.call(ACTION_CALL, len(api.actions))

    TabletopAPI._count_action = count_and_report


def _collect(program_globals: dict[str, Any], state: Any, context: dict[str, Any]) -> Any:
    return program_globals.get("ret_val")


def _plain(value: Any) -> Any:
    """numpy scalars and arrays (poses, positions) as JSON numbers and lists."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "tolist") and callable(value.tolist):
        return value.tolist()
    if isinstance(value, (bytes, bytearray)):
        return base64.b64encode(bytes(value)).decode()
    return value


TABLETOP = Profile(
    name="tabletop",
    # pybullet through app.tabletop.pybullet_quiet: its C module prints a line at import.
    preload=("numpy", "app.tabletop.pybullet_quiet", "pybullet_data", "shapely.geometry", "shapely.affinity",
             "app.tabletop.runner"),
    allowed_imports=frozenset(),
    setup=_setup,
    make_globals=_globals,
    collect=_collect,
    memory_mb=2048,
    extra={"spec": SPEC},
)
