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
from collections import namedtuple
from types import MappingProxyType

from app.core.answers import floatify_ans

# This module, runner, warm and protocol are what a warm parent imports, and every fork copies
# the parent's memory: typing and dataclasses (with inspect) would add 3 MB to each of them, a
# tenth of a fork's cost. Hence namedtuples and annotations that only type checkers read.
TYPE_CHECKING = False
if TYPE_CHECKING:
    from collections.abc import Callable
    from typing import Any

    #: make_globals(state, context, host) -> the program's globals (``__builtins__`` is added)
    MakeGlobals = Callable[[Any, dict, Any], dict]
    #: collect(program_globals, state, context) -> a JSON-able answer
    Collect = Callable[[dict, Any, dict], Any]


def _no_globals(state: Any, context: dict, host: Any) -> dict:
    return {}


def _no_answer(program_globals: dict, state: Any, context: dict) -> Any:
    return None


_PROFILE_FIELDS = ("name", "preload", "allowed_imports", "setup", "make_globals", "collect",
                   "allow_threads", "read_paths", "memory_mb", "extra", "normalize")


class Profile(namedtuple("_ProfileFields", _PROFILE_FIELDS,
                         defaults=((), frozenset(), None, _no_globals, _no_answer, False, (), None,
                                   MappingProxyType({}), None))):
    """What a warm parent loads and what its programs see (see the module docstring).

    - ``name``
    - ``preload``: modules the warm parent imports before it forks anyone
    - ``allowed_imports``: top-level module names a program may ``import``
    - ``setup``: runs once in the warm parent after the preload; its return value is ``state``
    - ``make_globals(state, context, host)``, ``collect(program_globals, state, context)``
    - ``allow_threads``: whether a program may start threads (math programs may not)
    - ``read_paths``: extra paths the sandbox mounts read-only (assets outside the Python install)
    - ``memory_mb``: overrides the pool's memory limit for this profile's programs, in MB
    - ``extra``: anything else (``extra["spec"]``: the profile's import path)
    - ``normalize(ans)``: runs in the HOST on the answer a run sent (after the host's own checks);
      ``collect`` runs in the run's process, which the program owns, so what it returns is
      not trusted to be normalised
    """

    __slots__ = ()

    name: str
    preload: tuple[str, ...]
    allowed_imports: frozenset[str]
    setup: Callable[[], Any] | None
    make_globals: MakeGlobals
    collect: Collect
    allow_threads: bool
    read_paths: tuple[str, ...]
    memory_mb: int | None
    extra: dict
    normalize: Callable[[Any], Any] | None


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
    normalize=floatify_ans,
)

#: standard modules the light pool leaves out: few programs import them, and every fork
#: would copy the memory they take (programs that name them go to the numpy pool)
HEAVY_STDLIB = ("cmath", "datetime", "decimal", "fractions", "random", "statistics")

#: the math profile without the heavy modules preloaded: forks are cheaper
MATH_LITE = Profile(
    name="math-lite",
    preload=tuple(m for m in MATH.preload if m not in ("numpy", "sympy", *HEAVY_STDLIB)),
    allowed_imports=MATH_ALLOWED_IMPORTS,
    collect=_math_answer,
    normalize=floatify_ans,
)
MATH_NUMPY = Profile(
    name="math-numpy",
    preload=tuple(m for m in MATH.preload if m != "sympy"),
    allowed_imports=MATH_ALLOWED_IMPORTS,
    collect=_math_answer,
    normalize=floatify_ans,
)
