"""The sandbox as the services use it: the math sandbox the settings describe, and Python
execution with a verdict."""

from __future__ import annotations

import math
import re
from typing import Any

from app.config import Settings
from app.core.answers import answers_match
from app.sandbox.host import RoutedSandbox, RunResult, Sandbox, math_sandbox

_SURROGATE = re.compile("[\ud800-\udfff]")


def make_math_sandbox(settings: Settings) -> RoutedSandbox:
    """The math sandbox the settings describe (not started: it starts on first use)."""
    return math_sandbox(
        workers=settings.sandbox.workers,
        timeout_s=settings.sandbox.timeout_s,
        memory_mb=settings.sandbox.memory_mb,
        max_output_chars=settings.sandbox.max_output_chars,
        max_timeout_s=settings.sandbox.timeout_max_s,
        isolation_mode=settings.sandbox.isolation,
    )


def clean_text(text: str) -> str:
    """Lone surrogates (``"\\udcff"``) cannot be sent as UTF-8: they become U+FFFD."""
    return _SURROGATE.sub("\ufffd", text)


def jsonable_answer(ans: Any) -> Any:
    """JSON has no NaN or infinity: those leave as the strings "nan", "inf", "-inf"."""
    if isinstance(ans, float) and not math.isfinite(ans):
        return str(ans)
    if isinstance(ans, str):
        return clean_text(ans)
    if isinstance(ans, list):
        return [jsonable_answer(a) for a in ans]
    if isinstance(ans, dict):
        return {str(k): jsonable_answer(v) for k, v in ans.items()}
    return ans


def execute_python(
    pool: Sandbox | RoutedSandbox,
    code: str,
    *,
    timeout_s: float | None = None,
    expected: Any = None,
    rel_tol: float | None = None,
    use_abs: bool = False,
) -> dict[str, Any]:
    """Run a PoT-style program; ``{ans, stdout, error, duration_ms}`` plus ``correct`` when
    ``expected`` is given (a program that failed is never correct)."""
    result: RunResult = pool.run(code, timeout_s=timeout_s)
    out: dict[str, Any] = {
        "ans": jsonable_answer(result.ans),
        "stdout": clean_text(result.stdout),
        "error": ({**result.error.as_dict(), "message": clean_text(result.error.message)}
                  if result.error else None),
        "duration_ms": round(result.duration_ms, 3),
    }
    if expected is not None:
        out["correct"] = result.error is None and answers_match(
            result.ans, expected, rel_tol=rel_tol, use_abs=use_abs)
    return out
