"""Run a robot program (CaP's language-model program) against a scene.

The program sees ``np``, everything in ``shapely.geometry`` and ``shapely.affinity``, the robot
API (``app.tabletop.primitives``) and four child programs, each an LLM call with its own
few-shot prompt (``app/tabletop/prompts/``) whose answer is code run in the same namespace:

| child | returns | prompt gets |
|---|---|---|
| ``parse_obj_name(query, context)`` | ``ret_val`` (names) | context line + ``# query.`` |
| ``parse_position(query)`` | ``ret_val`` (xy or points) | ``# query.`` |
| ``parse_question(query, context)`` | ``ret_val`` | context line + ``# query.`` |
| ``transform_shape_pts(query, shape_pts=...)`` | ``new_shape_pts`` | ``# query.`` |

A call to any other undefined function is answered before the program runs by an fgen-style
LLM call (``# define function: <call site>.``), recursively for what the new function calls.
Every LLM call goes through ``child_llm(role, prompt) -> completion`` with role one of
``parse_obj_name``, ``parse_position``, ``parse_question``, ``transform_shape_pts``, ``fgen``,
so the caller decides who answers (the worker, over the sandbox pipe).

With ``api`` a `TabletopAPI` over a scene (see app.tabletop.primitives):

    program = RobotProgram(api, child_llm=lambda role, prompt: "ret_val = 'red block'")
    program.run("put_first_on_second(parse_obj_name('the red one', ''), 'middle')")
"""

from __future__ import annotations

import ast
import builtins
import sys
import time
import types
from collections.abc import Callable
from functools import cache
from pathlib import Path

import numpy as np
import shapely.affinity
import shapely.geometry

from app.tabletop.primitives import TabletopAPI

ChildLLM = Callable[[str, str], str]

PROMPT_DIR = Path(__file__).resolve().parent / "prompts"
CHILD_PROGRAMS = {  # name -> (value it returns, whether the caller's context goes in the prompt)
    "parse_obj_name": ("ret_val", True),
    "parse_position": ("ret_val", False),
    "parse_question": ("ret_val", True),
    "transform_shape_pts": ("new_shape_pts", False),
}
FGEN_ROLE = "fgen"
FGEN_MAX_DEPTH = 3
MAX_CHILD_CALLS = 64
PROGRAM_FILENAME = "<robot>"
STOP_PREFIXES = ("#", "objects = [", "```")
# CaP prompts start with imports from these modules; they map onto the API namespace.
CAP_MODULES = ("env_utils", "plan_utils", "ctrl_utils", "utils")


class ProgramTimeout(BaseException):
    """The program ran past its time budget (child LLM time excluded).

    A BaseException so that a program's own ``except Exception`` cannot swallow it."""


class ChildProgramError(RuntimeError):
    """A child program (or generated function) was missing, empty or did not return."""


@cache
def load_prompt(role: str) -> str:
    """The few-shot prompt of a child program or of fgen."""
    return (PROMPT_DIR / f"{role}.txt").read_text().rstrip() + "\n"


def clean_completion(text: str) -> str:
    """CaP's stop rule: keep lines up to the first one starting with '#' or 'objects = ['.
    Leading blank lines and a Markdown code fence are dropped."""
    lines = text.replace("\r\n", "\n").split("\n")
    while lines and (not lines[0].strip() or lines[0].strip().startswith("```")):
        lines.pop(0)
    kept = []
    for line in lines:
        if line.lstrip().startswith(STOP_PREFIXES):
            break
        kept.append(line)
    return "\n".join(kept).rstrip() + "\n"


class _Clock:
    """A deadline on the program's own time; LLM calls pause it."""

    def __init__(self, timeout_s: float) -> None:
        self.timeout_s = timeout_s
        self.start = time.perf_counter()
        self.paused_s = 0.0

    def elapsed(self) -> float:
        return time.perf_counter() - self.start - self.paused_s

    def pause(self):
        clock = self

        class _Pause:
            def __enter__(self):
                self.t = time.perf_counter()

            def __exit__(self, *exc):
                clock.paused_s += time.perf_counter() - self.t

        return _Pause()


class RobotProgram:
    """One program run: its namespace, its child calls and its clock."""

    def __init__(self, api: TabletopAPI, child_llm: ChildLLM | None = None, *,
                 timeout_s: float = 60.0) -> None:
        self.api = api
        self.child_llm = child_llm
        self.clock = _Clock(timeout_s)
        self.child_calls: list[dict] = []
        self.globals = self._namespace()

    # ---- namespace ---------------------------------------------------------------------------
    def _namespace(self) -> dict:
        ns: dict = {"__builtins__": _program_builtins(self), "np": np, "numpy": np}
        for module in (shapely.geometry, shapely.affinity):
            for name in getattr(module, "__all__", dir(module)):
                if not name.startswith("_"):
                    ns[name] = getattr(module, name)
        ns.update(self.api.functions())
        for child in CHILD_PROGRAMS:
            ns[child] = self._child(child)
        return ns

    def cap_module(self) -> types.ModuleType:
        module = types.ModuleType("env_utils")
        for name, value in self.globals.items():
            if not name.startswith("__"):
                setattr(module, name, value)
        return module

    # ---- running -----------------------------------------------------------------------------
    def run(self, code: str) -> None:
        """Run ``code`` at the top level; raises what the program raises."""
        tree = ast.parse(code, PROGRAM_FILENAME)
        self._define_missing(tree, self.globals, depth=0)
        self._exec(compile(tree, PROGRAM_FILENAME, "exec"), self.globals)

    def _exec(self, compiled, namespace: dict) -> None:
        previous = sys.gettrace()
        sys.settrace(self._trace)
        try:
            exec(compiled, namespace)  # noqa: S102 - this process is the sandbox
        finally:
            sys.settrace(previous)

    def _trace(self, frame, event, arg):
        # Only the LLM's code is traced ("<robot...>" files); numpy and the sim run untraced.
        if not frame.f_code.co_filename.startswith("<robot"):
            return None
        if self.clock.elapsed() > self.clock.timeout_s:
            raise ProgramTimeout(f"the program ran longer than {self.clock.timeout_s:g} s")
        return self._trace_line

    def _trace_line(self, frame, event, arg):
        if self.clock.elapsed() > self.clock.timeout_s:
            raise ProgramTimeout(f"the program ran longer than {self.clock.timeout_s:g} s")
        return self._trace_line

    # ---- LLM calls ---------------------------------------------------------------------------
    def _ask(self, role: str, prompt: str, query: str) -> str:
        if self.child_llm is None:
            raise ChildProgramError(f"{role}({query!r}) needs an LLM, and none was given")
        if len(self.child_calls) >= MAX_CHILD_CALLS:
            raise ChildProgramError(f"more than {MAX_CHILD_CALLS} child LLM calls")
        previous = sys.gettrace()
        sys.settrace(None)  # the callable is host code; keep it untraced and off the clock
        try:
            with self.clock.pause():
                completion = self.child_llm(role, prompt)
        finally:
            sys.settrace(previous)
        if not isinstance(completion, str):
            raise ChildProgramError(f"{role} answer must be text, got {type(completion).__name__}")
        code = clean_completion(completion)
        self.child_calls.append({"role": role, "query": query, "code": code})
        return code

    def _child(self, role: str):
        return_name, with_context = CHILD_PROGRAMS[role]
        program = self

        def child(query, context="", **kwargs):
            prompt = load_prompt(role)
            if with_context and context:
                prompt += f"{context}\n"
            prompt += f"# {query}."
            code = program._ask(role, prompt, str(query))
            filename = f"<robot:{role}>"
            try:
                tree = ast.parse(code, filename)
            except SyntaxError as exc:
                raise ChildProgramError(f"{role}({query!r}) answered code that does not parse: "
                                        f"{exc.msg} (line {exc.lineno})") from None
            namespace = dict(program.globals)
            namespace.update(kwargs)
            program._define_missing(tree, namespace, depth=1)
            program._exec(compile(tree, filename, "exec"), namespace)
            if return_name not in namespace:
                raise ChildProgramError(f"{role}({query!r}) did not set {return_name}")
            return namespace[return_name]

        child.__name__ = role
        return child

    def _define_missing(self, tree: ast.AST, namespace: dict, depth: int) -> None:
        """fgen: ask the LLM for every function the code calls but nothing defines."""
        for name, signature in undefined_calls(tree, namespace):
            if depth >= FGEN_MAX_DEPTH:
                raise ChildProgramError(f"function {name} is undefined (fgen depth limit)")
            prompt = load_prompt(FGEN_ROLE) + f"\n# define function: {signature}."
            code = self._ask(FGEN_ROLE, prompt, signature)
            filename = f"<robot:fgen:{name}>"
            try:
                sub = ast.parse(code, filename)
            except SyntaxError as exc:
                raise ChildProgramError(f"the generated {name} does not parse: {exc.msg}") from None
            self._define_missing(sub, namespace, depth + 1)
            self._exec(compile(sub, filename, "exec"), namespace)
            if not callable(namespace.get(name)):
                raise ChildProgramError(f"the generated code does not define function {name}")


def undefined_calls(tree: ast.AST, namespace: dict) -> list[tuple[str, str]]:
    """(name, call-site signature) for each function called in ``tree`` that neither the
    namespace, the builtins nor the code itself defines."""
    defined: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            defined.add(node.name)
            args = node.args
            for a in [*args.posonlyargs, *args.args, *args.kwonlyargs, args.vararg, args.kwarg]:
                if a is not None:
                    defined.add(a.arg)
        elif isinstance(node, ast.Lambda):
            for a in node.args.args:
                defined.add(a.arg)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, (ast.Store, ast.Del)):
            defined.add(node.id)
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            for alias in node.names:
                defined.add((alias.asname or alias.name).split(".")[0])
        elif isinstance(node, ast.ExceptHandler) and node.name:
            defined.add(node.name)
    signatures: dict[str, str] = {}
    parents: dict[int, ast.AST] = {}
    for node in ast.walk(tree):
        for child in ast.iter_child_nodes(node):
            parents[id(child)] = node
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)):
            continue
        name = node.func.id
        if name in defined or name in namespace or hasattr(builtins, name) or name in signatures:
            continue
        signature = ast.unparse(node)
        parent = parents.get(id(node))
        if isinstance(parent, ast.Assign) and parent.value is node:
            signature = f"{', '.join(ast.unparse(t) for t in parent.targets)} = {signature}"
        signatures[name] = signature
    return list(signatures.items())


def _program_builtins(program: RobotProgram) -> dict:
    """The real builtins, with imports of CaP's helper modules mapped onto the namespace."""
    real_import = builtins.__import__

    def cap_import(name, globals=None, locals=None, fromlist=(), level=0):
        if name.split(".")[0] in CAP_MODULES:
            return program.cap_module()
        return real_import(name, globals, locals, fromlist, level)

    table = dict(vars(builtins))
    table["__import__"] = cap_import
    return table
