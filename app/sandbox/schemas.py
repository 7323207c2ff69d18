"""Request and response bodies of POST /v1/execute (kind "python")."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field


class ExecuteIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    kind: Literal["python"] = Field(
        default="python", description='"python": a program that sets `ans`, run in the sandbox')
    code: str = Field(min_length=1, max_length=100_000, description="the program")
    timeout_s: float | None = Field(
        default=None, gt=0, strict=True, description="wall-clock limit in seconds (default 5, as PoT)")
    expected: float | bool | str | None = Field(
        default=None, description="the gold answer; when given, the response has `correct`")
    rel_tol: float | None = Field(
        default=None, ge=0, le=1, strict=True, description="also accept answers this relatively close")
    use_abs: bool = Field(default=False, strict=True, description="compare abs(ans), as PoT does for SVAMP")


class ExecuteError(BaseModel):
    type: str = Field(description="the exception's name, or Timeout, OutputLimitExceeded, "
                                  "SandboxViolation, Killed, Crashed, SandboxError")
    message: str
    line: int | None = Field(default=None, description="line in the program, when known")


class ExecuteOut(BaseModel):
    ans: Any = Field(description="`ans` normalised as PoT's floatify_ans (float, str, bool, "
                                 "null)")
    stdout: str
    error: ExecuteError | None = Field(description="null when the program finished")
    duration_ms: float = Field(description="the program's own run time")
    correct: bool | None = Field(default=None, description="only when `expected` was sent")
