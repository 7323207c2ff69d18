"""The body of POST /v1/augment."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from app.examples.schemas import POOL_NAME_PATTERN


class AugmentIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    pool: str = Field(pattern=POOL_NAME_PATTERN, description="The pool whose examples to augment")
    example_ids: list[int] | None = Field(
        default=None, min_length=1, description="Augment these examples (default: every "
        "example of origin seed)")
    stages: list[Literal[1, 2, 3]] = Field(
        default=[1, 2, 3], min_length=1, description="1: rephrase; 2: answer from other "
        "examples; 3: modify the answer and write its question")
    iterations: int = Field(default=1, ge=1, description="Stage 3 iterations T, each building on "
                            "the last (at most EXEMPLAR_AUGMENT_MAX_ITERATIONS)")
    retries: int = Field(default=2, ge=0, description="Tries after the first, per stage and "
                         "iteration (at most EXEMPLAR_AUGMENT_MAX_RETRIES)")

    @field_validator("stages")
    @classmethod
    def _unique(cls, v: list[int]) -> list[int]:
        return sorted(set(v))
