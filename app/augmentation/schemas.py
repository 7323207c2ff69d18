"""The body of POST /v1/augment (also the job's payload and what `exemplar augment` builds)
and the job's result."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_serializer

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


class AugmentCounts(BaseModel):
    seeds: int
    accepted: int
    created: int = Field(description="accepted examples written by this run")
    already_stored: int = Field(description="accepted examples the pool already held (a rerun)")
    rejected: int
    skipped: int
    attempts: int
    llm_calls: int


class AcceptedOut(BaseModel):
    """An accepted example, as stored (origin ``augmented``)."""

    id: int
    parent_id: int
    seed_id: int
    stage: int
    iteration: int
    question: str
    passage: str | None
    answer: str
    expected_output: Any
    stored: Literal["created", "existing"]


class RejectedOut(BaseModel):
    """One failed try and the check it failed; fields that do not apply are left out."""

    seed_id: int
    stage: int
    iteration: int
    attempt: int
    reason: str
    detail: str | None = None
    question: str | None = None
    answer: str | None = None
    inferred: str | None = None

    @model_serializer(mode="wrap")
    def _without_unset(self, handler: Any) -> dict[str, Any]:
        return {k: v for k, v in handler(self).items() if v is not None}


class SkippedOut(BaseModel):
    seed_id: int
    reason: str


class AugmentResult(BaseModel):
    """The result of an augment job (and of ``exemplar augment --output``)."""

    model_config = ConfigDict(populate_by_name=True)

    pool: str
    domain: str
    stages: list[int]
    iterations: int
    retries: int
    counts: AugmentCounts
    yield_: float | None = Field(alias="yield", description="accepted / attempts")
    llm_calls_per_accepted: float | None
    accepted: list[AcceptedOut]
    rejected: list[RejectedOut]
    skipped: list[SkippedOut]

    def as_json(self) -> dict[str, Any]:
        return self.model_dump(mode="json", by_alias=True)
