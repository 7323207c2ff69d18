"""The sandbox profile of the ``python`` domain: programs over plain data that leave ``ans``.

As `app.sandbox.profiles.MATH`, but ``ans`` comes back as the JSON value it is (a list stays a
list, a dict a dict; tuples and sets become lists, other objects their ``repr``), which is what
the domain's checks compare, and a few more standard modules may be imported.
"""

from __future__ import annotations

from app.sandbox.profiles import Profile

TYPE_CHECKING = False  # typing stays out of the warm parent (see app.sandbox.profiles)
if TYPE_CHECKING:
    from typing import Any

    from app.config import Settings
    from app.sandbox.host import Sandbox

PYTHON_MODULES = (
    "math", "itertools", "functools", "collections", "operator", "heapq", "bisect", "string",
    "re", "json", "copy", "statistics", "fractions", "decimal", "datetime", "textwrap",
    "dataclasses", "enum",
)
PYTHON_ALLOWED_IMPORTS = frozenset(PYTHON_MODULES)
_MAX_DEPTH = 32


def as_json(value: Any, depth: int = 0) -> Any:
    """A program's value as JSON data (in the sandbox's child, before it is sent).

    >>> as_json({"b": (1, 2), 3: {4}})
    {'b': [1, 2], '3': [4]}
    """
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if depth >= _MAX_DEPTH:
        return repr(value)[:200]
    if isinstance(value, dict):
        return {str(k): as_json(v, depth + 1) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [as_json(v, depth + 1) for v in value]
    if isinstance(value, (set, frozenset)):
        items = [as_json(v, depth + 1) for v in value]
        try:
            return sorted(items)
        except TypeError:
            return items
    return repr(value)[:1000]


def _answer(program_globals: dict, state: Any, context: dict) -> Any:
    return as_json(program_globals.get("ans"))


PYTHON = Profile(
    name="python",
    preload=tuple(m for m in PYTHON_MODULES if m not in ("dataclasses", "enum")),
    allowed_imports=PYTHON_ALLOWED_IMPORTS,
    collect=_answer,
    extra={"spec": "app.domains.python_profile:PYTHON"},
)


def make_python_sandbox(settings: Settings) -> Sandbox:
    """The python domain's sandbox as the settings describe the math one (not started)."""
    from app.sandbox import Sandbox

    return Sandbox("app.domains.python_profile:PYTHON", workers=settings.sandbox.workers,
                       timeout_s=settings.sandbox.timeout_s, memory_mb=settings.sandbox.memory_mb,
                       max_output_chars=settings.sandbox.max_output_chars,
                       max_timeout_s=settings.sandbox.timeout_max_s,
                       isolation_mode=settings.sandbox.isolation)
