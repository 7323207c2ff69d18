"""Profiles: what a warm parent preloads and what the programs it runs can see.

A profile is named by an import path (``"app.sandbox.profiles:MATH"``) because it is loaded again
inside the sandbox, in the warm parent, which imports :attr:`Profile.preload`, runs
:attr:`Profile.setup` once, and then for every program forks a child that calls
:attr:`Profile.make_globals` to build the program's globals and, after the program ran,
:attr:`Profile.collect` to turn them into the JSON answer. All four run in the sandbox, so a
profile may hold heavy state (a PyBullet scene) that the host never touches.
"""

from __future__ import annotations

import importlib
import importlib.util
from dataclasses import dataclass, field
from typing import Any, Callable

from app.core.answers import floatify_ans

#: make_globals(state, context, host) -> the program's globals (``__builtins__`` is added later)
MakeGlobals = Callable[[Any, dict, "Any"], dict]
#: collect(program_globals, state, context) -> a JSON-able answer
Collect = Callable[[dict, Any, dict], Any]


def _no_globals(state: Any, context: dict, host: Any) -> dict:
    return {}


def _no_answer(program_globals: dict, state: Any, context: dict) -> Any:
    return None


@dataclass(frozen=True)
class Profile:
    """What a warm parent loads and what its programs see (see the module docstring)."""

    name: str
    #: modules the warm parent imports before it forks anyone
    preload: tuple[str, ...] = ()
    #: top-level module names a program may ``import``
    allowed_imports: frozenset[str] = frozenset()
    #: runs once in the warm parent after the preload; its return value is ``state``
    setup: Callable[[], Any] | None = None
    make_globals: MakeGlobals = _no_globals
    collect: Collect = _no_answer
    #: whether a program may start threads (math programs may not)
    allow_threads: bool = False
    #: extra paths the sandbox mounts read-only (asset folders outside the Python install)
    read_paths: tuple[str, ...] = ()
    #: overrides the pool's memory limit for this profile's programs, in MB
    memory_mb: int | None = None
    extra: dict = field(default_factory=dict)


def load_profile(spec: str | Profile) -> Profile:
    """``"package.module:NAME"`` -> the Profile object it names."""
    if isinstance(spec, Profile):
        return spec
    module_name, _, attr = spec.partition(":")
    if not attr:
        raise ValueError(f"profile {spec!r} must look like 'package.module:NAME'")
    profile = getattr(importlib.import_module(module_name), attr)
    if not isinstance(profile, Profile):
        raise TypeError(f"{spec} is a {type(profile).__name__}, not a Profile")
    return profile


def profile_spec(profile: str | Profile) -> str:
    """The import path of a profile, for sending to a warm parent."""
    if isinstance(profile, str):
        return profile
    for module_name, attr in _known_profiles():
        if getattr(importlib.import_module(module_name), attr, None) is profile:
            return f"{module_name}:{attr}"
    spec = profile.extra.get("spec")
    if not spec:
        raise ValueError(
            f"profile {profile.name!r} has no import path: pass 'module:NAME' or set extra['spec']"
        )
    return spec


def _known_profiles() -> list[tuple[str, str]]:
    return [(__name__, "MATH"), (__name__, "MATH_LITE"), (__name__, "MATH_NUMPY")]


# --- the math profile: PoT programs that set ``ans`` ----------------------------------------

_MATH_MODULES = (
    "math", "cmath", "fractions", "decimal", "datetime", "itertools", "functools", "statistics",
    "collections", "operator", "heapq", "bisect", "string", "re", "random", "numpy",
)
_HAS_SYMPY = importlib.util.find_spec("sympy") is not None
MATH_ALLOWED_IMPORTS = frozenset(_MATH_MODULES + (("sympy",) if _HAS_SYMPY else ()))


def _math_answer(program_globals: dict, state: Any, context: dict) -> Any:
    return floatify_ans(program_globals.get(context.get("answer_name", "ans")))


MATH = Profile(
    name="math",
    preload=tuple(sorted(MATH_ALLOWED_IMPORTS)) + ("app.core.answers",),
    allowed_imports=MATH_ALLOWED_IMPORTS,
    collect=_math_answer,
)

#: the math profile without the heavy modules preloaded: forks are cheaper
MATH_LITE = Profile(
    name="math-lite",
    preload=tuple(m for m in MATH.preload if m not in ("numpy", "sympy")),
    allowed_imports=MATH_ALLOWED_IMPORTS,
    collect=_math_answer,
)
MATH_NUMPY = Profile(
    name="math-numpy",
    preload=tuple(m for m in MATH.preload if m != "sympy"),
    allowed_imports=MATH_ALLOWED_IMPORTS,
    collect=_math_answer,
)
