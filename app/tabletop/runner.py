"""The one entry point the worker calls: run a robot program in a scene and report.

The scene lives in a module-level ``TabletopEnv`` made once per process: ``preload()`` builds it
(and reads the prompts, imports the PNG encoder, renders once) so that a warm sandbox parent can
pay for it before forking. Nothing here touches a database, the network or FastAPI.

    >>> from app.tabletop.runner import run_episode
    >>> out = run_episode("put_first_on_second('red block', 'blue bowl')",
    ...                   scene={"objects": ["red block", "blue bowl"], "seed": 1})
    >>> out["error"], out["actions"][0]["held"]
    (None, 'red block')
"""

from __future__ import annotations

import functools
import time
import traceback

from app.tabletop import render
from app.tabletop.env import TIME_STEP_S, TabletopEnv, scene_key
from app.tabletop.lmp import (
    CHILD_PROGRAMS,
    FGEN_ROLE,
    PROGRAM_FILENAME,
    ChildLLM,
    RobotProgram,
    load_prompt,
)
from app.tabletop.primitives import TabletopAPI
from app.tabletop.scene import normalize_scene
from app.tabletop.tasks import check_success, task_from_spec

TASK_FIELDS = ("template", "split", "seed", "attributes", "instruction", "query", "referents")


class EpisodeInputError(ValueError):
    """Bad ``scene`` / ``task`` arguments (the caller's fault, not the program's)."""


@functools.cache
def get_env() -> TabletopEnv:
    """This process's scene (a sandbox's warm parent builds it; its children inherit it)."""
    return TabletopEnv()


def preload() -> TabletopEnv:
    """Build the scene and touch everything an episode needs, so that a forked child does no
    file access or slow first-time work. Safe to call more than once."""
    env = get_env()
    for role in (*CHILD_PROGRAMS, FGEN_ROLE):
        load_prompt(role)
    _set_scene(env, [{"name": "red block", "position": [0.0, -0.5]},
                     {"name": "blue bowl", "position": [0.1, -0.4]},
                     {"name": "green plate", "position": [-0.1, -0.4]}])
    render.render_png(env, 32, 24)
    return env


def _set_scene(env: TabletopEnv, objects: list[dict]) -> None:
    """Build the scene's objects, or only restore its initial state if it is the same one."""
    if env.scene_key == scene_key(objects):
        env.reset()
    else:
        env.set_scene(objects)


def run_episode(code: str, *, scene: dict | list | None = None, task: dict | None = None,
                child_llm: ChildLLM | None = None, timeout_s: float = 60,
                max_actions: int = 200, render_images: bool = True) -> dict:
    """Run robot ``code`` once in a scene (explicit, or sampled from ``task``) and report.

    Arguments:
      code: CaP-style robot Python (the body under ``# <instruction>.``).
      scene: ``{"objects": [name | {"name", "position": [x, y]}, ...], "seed": int}`` (or just
        the list); names without a position are placed by the seeded sampler.
      task: ``{"template": id or SI1..UI6, "attributes": {...}?, "seed": int?, "split":
        "seen"|"unseen"?}`` or a full task from ``tasks.make_task``; its scene is used and its
        success check decides ``success``. Give ``scene`` or ``task``, not both.
      child_llm: ``(role, prompt) -> completion`` answering the child programs and fgen
        (roles: parse_obj_name, parse_position, parse_question, transform_shape_pts, fgen);
        without it such a call is an error of the program.
      timeout_s: budget of the program's own time; time spent in ``child_llm`` is not counted.
      max_actions: robot actions (pick-and-places, pointings) allowed.
      render_images: set False to skip the PNGs (benchmarks).

    Returns a dict, JSON-able except the PNG bytes under ``images``:
      ``success``: bool, or None without a task (a crash is False);
      ``error``: None, or ``{"type": "NameError", "message": "...", "line": 3}`` (line in
        ``code``, or None); timeouts are type ``ProgramTimeout``, the cap
        ``RobotActionLimitExceeded``, bad child answers ``ChildProgramError``;
      ``actions``: ``[{"name": "put_first_on_second", "args": [first, second], "pick": [x, y],
        "place": [x, y], "held": name | None, "sim_steps": n} | {"name": "point_gripper_to",
        "args": [pos], "target": [x, y], "sim_steps": n}, ...]``;
      ``final_poses`` / ``initial_poses``: ``{name: {"position": [x, y, z],
        "orientation": [qx, qy, qz, qw]}}``;
      ``scene``: the objects as placed, ``[{"name", "position": [x, y]}]``;
      ``said``: messages passed to ``say``;
      ``child_calls``: ``[{"role", "query", "code"}]``, the cleaned answers of ``child_llm``;
      ``task``: ``{template, split, seed, attributes, instruction, query, referents}`` or None;
      ``timing``: ``{"wall_s", "sim_steps", "sim_s"}``;
      ``images``: ``{"before": png bytes, "after": png bytes}`` (empty when not rendered).

    Raises EpisodeInputError for a bad ``scene``/``task`` (nothing is run then).
    """
    wall_start = time.perf_counter()
    if not isinstance(code, str):
        raise EpisodeInputError("code must be a string of Python")
    if scene is not None and task is not None:
        raise EpisodeInputError("give either scene or task, not both (a task samples its scene)")
    try:
        if task is not None:
            task = task_from_spec(task)
            objects = task["scene"]
        elif scene is not None:
            objects = normalize_scene(scene)
        else:
            raise EpisodeInputError("give a scene {\"objects\": [...]} or a task {\"template\": ...}")
    except EpisodeInputError:
        raise
    except (ValueError, KeyError, TypeError) as exc:
        raise EpisodeInputError(str(exc)) from None

    env = get_env()
    try:
        _set_scene(env, objects)
    except ValueError as exc:
        raise EpisodeInputError(str(exc)) from None
    initial_poses = env.object_poses()
    images: dict[str, bytes] = {}
    if render_images:
        images["before"] = render.render_png(env)

    api = TabletopAPI(env, max_actions=max_actions)
    program = RobotProgram(api, child_llm, timeout_s=timeout_s)
    error = None
    try:
        program.run(code)
    except KeyboardInterrupt:
        raise
    except BaseException as exc:  # noqa: BLE001 - every failure of the program is reported
        error = describe_error(exc)
    env.settle()
    final_poses = env.object_poses()

    success = None
    if task is not None:
        success = error is None and check_success(task, final_poses)
    if render_images:
        images["after"] = render.render_png(env)
    return {
        "success": success,
        "error": error,
        "actions": api.actions,
        "final_poses": final_poses,
        "initial_poses": initial_poses,
        "scene": [{"name": o["name"], "position": list(o["position"])} for o in objects],
        "said": api.said,
        "child_calls": program.child_calls,
        "task": {k: task[k] for k in TASK_FIELDS} if task is not None else None,
        "timing": {"wall_s": round(time.perf_counter() - wall_start, 4),
                   "sim_steps": env.sim_steps, "sim_s": round(env.sim_steps * TIME_STEP_S, 3)},
        "images": images,
    }


def describe_error(exc: BaseException) -> dict:
    """{type, message, line}: the line is the last one of the top-level program on the stack."""
    line = None
    if isinstance(exc, SyntaxError) and exc.filename == PROGRAM_FILENAME:
        line = exc.lineno
    for frame, lineno in traceback.walk_tb(exc.__traceback__):
        if frame.f_code.co_filename == PROGRAM_FILENAME:
            line = lineno
    message = str(exc) if not isinstance(exc, SyntaxError) else exc.msg
    return {"type": type(exc).__name__, "message": message[:2000], "line": line}
