"""Running a solve's program in the python domain (`app.solve.solver` picks this for pools of
domain ``python``): the python sandbox, and the expected ``ans`` compared as a whole value."""

from __future__ import annotations

from typing import Any

from app.domains.checks import Runner, values_equal


def execute_program(pool: Runner, code: str, *, timeout_s: float | None = None,
                    expected: Any = None, **_pot_options: Any) -> dict[str, Any]:
    """As `app.sandbox.execution.execute_python` (``{ans, stdout, error, duration_ms}``, plus
    ``correct`` with ``expected``), with ``ans`` the program's JSON value."""
    from app.sandbox.execution import clean_text, jsonable_answer

    result = pool.run(code, timeout_s=timeout_s)
    out: dict[str, Any] = {
        "ans": jsonable_answer(result.ans),
        "stdout": clean_text(result.stdout),
        "error": ({**result.error.as_dict(), "message": clean_text(result.error.message)}
                  if result.error else None),
        "duration_ms": round(result.duration_ms, 3),
    }
    if expected is not None:
        out["correct"] = result.error is None and values_equal(result.ans, expected)
    return out
