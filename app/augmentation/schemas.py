"""The body of POST /v1/augment."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from app.examples.schemas import POOL_NAME_PATTERN
from app.schema_types import DbId


class AugmentIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    pool: str = Field(pattern=POOL_NAME_PATTERN, description="The pool whose examples to augment")
    example_ids: list[DbId] | None = Field(
        default=None, min_length=1, description="Augment these examples (default: every "
        "example of origin seed)")
    stages: list[Literal[1, 2, 3]] = Field(
        default=[1, 2, 3], min_length=1, description="1: rephrase; 2: answer from other "
        "examples; 3: modify the answer and write its question")
    iterations: int = Field(default=1, ge=1, strict=True, description="Stage 3 iterations T, each building on "
                            "the last (at most EXEMPLAR_AUGMENT_MAX_ITERATIONS)")
    retries: int = Field(default=2, ge=0, strict=True, description="Tries after the first, per stage and "
                         "iteration (at most EXEMPLAR_AUGMENT_MAX_RETRIES)")

    @field_validator("stages", mode="before")
    @classmethod
    def _integers(cls, v: object) -> object:
        # Literal[1, 2, 3] alone takes true for 1 and 1.0 for 1 (they compare equal).
        if isinstance(v, list) and any(type(x) is not int for x in v):
            raise ValueError("stages are the integers 1, 2 and 3")
        return v

    @field_validator("stages")
    @classmethod
    def _unique(cls, v: list[int]) -> list[int]:
        return sorted(set(v))
