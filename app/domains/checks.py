"""Checking an answer against its pool's domain before it is stored (imports, edits, python
examples): does a math program run and set ``ans``, does a robot program parse, does a python
program pass what its pool declares.

    checker = AnswerChecker(services)            # the sandboxes of `app.services.Services`
    checker.check(pool, "ans = 2 + 2").ok        # True for a math pool
    checker.check(pool, "#### 72").reason        # 'SyntaxError: invalid syntax (line 1)'
"""

from __future__ import annotations

import ast
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

from app.domains import PYTHON_DOMAIN
from app.errors import Unavailable

TESTS_KEY = "tests"  # metadata key holding a python example's assertions
_TESTS_MARK = "# --- tests ---"


class Runner(Protocol):
    """A sandbox pool (`app.sandbox.Sandbox`, `RoutedSandbox`)."""

    def run(self, code: str, *, timeout_s: float | None = None) -> Any: ...


class PoolLike(Protocol):
    domain: str
    answer_check: str | None


@dataclass(frozen=True)
class Check:
    """Whether an answer passed its domain's check; ``reason`` says why not; ``ans`` is what a
    program left (math, python)."""

    ok: bool
    reason: str | None = None
    ans: Any = None


class CanonicalAnswer(str):
    """A python-domain ``ans`` as its canonical JSON text: Program-of-Thought comparison
    (`app.core.answers.answers_match`), which the augmentation's consistency check uses, then
    compares the whole value (PoT's own rule would compare a list by its first item); ``value``
    is the data itself.

    >>> a = CanonicalAnswer.of([3, 1])
    >>> str(a), a.value
    ('[3, 1]', [3, 1])
    """

    value: Any

    @classmethod
    def of(cls, value: Any) -> CanonicalAnswer:
        text = cls(json.dumps(value, sort_keys=True, ensure_ascii=False))
        text.value = value
        return text


def values_equal(got: Any, want: Any, *, rel_tol: float = 1e-9) -> bool:
    """JSON values equal as a python example's expected ``ans``: the same structure, numbers
    within ``rel_tol`` (1 == 1.0; a bool is not a number), strings exactly.

    >>> values_equal({"a": [1, 2.0]}, {"a": [1.0, 2]}), values_equal([1, 2], [2, 1])
    (True, False)
    >>> values_equal(True, 1)
    False
    """
    if isinstance(got, bool) or isinstance(want, bool):
        return isinstance(got, bool) and isinstance(want, bool) and got == want
    if isinstance(got, (int, float)) and isinstance(want, (int, float)):
        if isinstance(got, float) and math.isnan(got):
            return False
        return math.isclose(got, want, rel_tol=rel_tol, abs_tol=rel_tol)
    if isinstance(got, list) and isinstance(want, list):
        return len(got) == len(want) and all(values_equal(g, w) for g, w in zip(got, want))
    if isinstance(got, dict) and isinstance(want, dict):
        return got.keys() == want.keys() and all(values_equal(got[k], want[k]) for k in got)
    return type(got) is type(want) and got == want


def parse_reason(program: str) -> str | None:
    """None when ``program`` parses as Python, else why not (with the line)."""
    try:
        ast.parse(program)
    except SyntaxError as exc:
        return f"SyntaxError: {exc.msg} (line {exc.lineno})"
    return None


def with_tests(program: str, tests: str) -> tuple[str, int]:
    """The program with its tests after it, and the line the tests start on."""
    head = program.rstrip("\n") + "\n\n" + _TESTS_MARK + "\n"
    return head + tests, head.count("\n") + 1


def _error_text(error: Any, tests_from: int | None = None) -> str:
    line = getattr(error, "line", None)
    where = ""
    if line is not None:
        where = (f" (line {line - tests_from + 1} of the tests)" if tests_from and line >= tests_from
                 else f" (line {line})")
    message = str(getattr(error, "message", "") or "")
    kind = getattr(error, "type", "Error")
    prefix = "tests failed: " if tests_from and line is not None and line >= tests_from else ""
    return f"{prefix}{kind}: {message}"[:300] + where


def run_math(pool: Runner, program: str, *, timeout_s: float | None = None) -> Check:
    """A PoT program must run and set ``ans``."""
    reason = parse_reason(program)
    if reason:
        return Check(False, reason)
    result = pool.run(program, timeout_s=timeout_s)
    if result.error is not None:
        return Check(False, _error_text(result.error))
    if result.ans is None:
        return Check(False, "NoAnswer: the program ran but did not set ans")
    return Check(True, ans=result.ans)


def run_python(pool: Runner, program: str, *, answer_check: str, expected: Any,
               tests: str | None, timeout_s: float | None = None) -> Check:
    """A python-domain program: with ``answer_check`` "ans" its ``ans`` must equal ``expected``;
    with "tests" the tests run right after it (same namespace) and must not raise."""
    reason = parse_reason(program)
    if reason:
        return Check(False, reason)
    if answer_check == "tests":
        if not tests or not str(tests).strip():
            return Check(False, f"no tests: a pool that checks by tests needs metadata.{TESTS_KEY} "
                         "(assertions run after the program)")
        tests_reason = parse_reason(str(tests))
        if tests_reason:
            return Check(False, f"tests do not parse: {tests_reason}")
        code, tests_from = with_tests(program, str(tests))
        result = pool.run(code, timeout_s=timeout_s)
        if result.error is not None:
            return Check(False, _error_text(result.error, tests_from))
        return Check(True, ans=result.ans)
    if expected is None:
        return Check(False, "no expected_output: a pool that checks by ans needs each example's "
                     "expected ans in expected_output")
    result = pool.run(program, timeout_s=timeout_s)
    if result.error is not None:
        return Check(False, _error_text(result.error))
    if result.ans is None:
        return Check(False, "NoAnswer: the program ran but did not set ans")
    if not values_equal(result.ans, expected):
        shown = json.dumps(result.ans, ensure_ascii=False)[:120]
        want = json.dumps(expected, ensure_ascii=False)[:120]
        return Check(False, f"WrongAnswer: ans is {shown}, expected_output is {want}", result.ans)
    return Check(True, ans=result.ans)


class AnswerChecker:
    """The checks of every domain over a process's sandboxes (`Services`)."""

    def __init__(self, services: Any) -> None:
        self.services = services

    def check(self, pool: PoolLike, answer: str, *, expected_output: Any = None,
              metadata: Mapping[str, Any] | None = None) -> Check:
        from app.sandbox import SandboxUnavailable

        try:
            if pool.domain == "tabletop":
                reason = parse_reason(answer)
                return Check(reason is None, reason)
            if pool.domain == PYTHON_DOMAIN:
                return run_python(self.services.python_sandbox, answer,
                                  answer_check=pool.answer_check or "ans",
                                  expected=expected_output,
                                  tests=(metadata or {}).get(TESTS_KEY))
            return run_math(self.services.math_sandbox, answer)
        except SandboxUnavailable as exc:
            raise Unavailable(f"the sandbox is not available to check answers: {exc}") from None


def check_python_batch(pool: PoolLike, drafts: Any, checker: AnswerChecker) -> None:
    """A python pool's examples must pass its check: InvalidInput naming the first that fails
    (other domains: nothing to do here)."""
    from app.errors import InvalidInput

    if pool.domain != PYTHON_DOMAIN:
        return
    for index, draft in enumerate(drafts):
        verdict = checker.check(pool, draft.answer, expected_output=draft.expected_output,
                                metadata=draft.metadata)
        if not verdict.ok:
            raise InvalidInput(f"examples.{index}: {verdict.reason}", field=f"examples.{index}.answer")
