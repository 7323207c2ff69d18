"""A small profile that shows (and tests) the reuse interface: context in, host calls out.

See the docstring of :mod:`app.sandbox` for how it is used.
"""

from __future__ import annotations

from typing import Any

from app.sandbox.profiles import Profile


def _setup() -> dict[str, Any]:
    return {"table": "wooden"}  # stands for a preloaded scene


def _globals(state: dict, context: dict, host: Any) -> dict[str, Any]:
    return {
        "objects": list(context.get("objects", [])),
        "table": state["table"],
        "parse_obj_name": lambda text: host.call("parse_obj_name", text),
    }


def _answer(program_globals: dict, state: dict, context: dict) -> Any:
    return program_globals.get("ret_val")


ROBOT_EXAMPLE = Profile(
    name="robot-example",
    preload=("numpy",),
    allowed_imports=frozenset({"numpy", "math"}),
    setup=_setup,
    make_globals=_globals,
    collect=_answer,
)
