"""Request and response shapes of the review loop (app/examples/review.py)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    ValidationInfo,
    field_validator,
    model_validator,
)

from app.examples.limits import limits_of
from app.examples.schemas import PlainText, ReviewState, bounded_text, check_json_value
from app.schema_types import DbId, UTCDateTime

Decision = Literal["approved", "rejected", "pending"]
# a decision is recorded as the state it sets (a seed set back to `seed` included)
EventAction = Literal["created", "edited", "approved", "rejected", "pending", "seed", "deleted"]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ExamplePatch(_Strict):
    """Fields to change; those left out stay. A changed question, passage or answer is
    embedded again; a changed answer, expected_output or metadata is checked again against the
    pool's domain (a failing check is a 422 and nothing changes)."""

    model_config = ConfigDict(extra="forbid", json_schema_extra={"minProperties": 1})

    question: str | None = None
    answer: str | None = None
    passage: str | None = Field(default=None, description="An empty string removes the passage.")
    metadata: dict[str, Any] | None = Field(default=None, description="Replaces the metadata.")
    expected_output: Any = None
    review_state: ReviewState | None = Field(
        default=None, description="approved or rejected; pending for an augmented example, seed "
        "for a seed example")
    reason: PlainText | None = Field(default=None, max_length=2000,
                                     description="Why (kept in the example's history).")

    @field_validator("question", "answer")
    @classmethod
    def _texts(cls, v: str | None, info: ValidationInfo) -> str | None:
        return None if v is None else bounded_text(v, str(info.field_name), required=True,
                                                   limits=limits_of(info))

    @field_validator("passage")
    @classmethod
    def _passage(cls, v: str | None, info: ValidationInfo) -> str | None:
        return bounded_text(v, "passage", required=False, limits=limits_of(info))

    # the same bounds as a new example's (depth, size, finite numbers, no lone surrogates)
    @field_validator("metadata")
    @classmethod
    def _metadata(cls, v: dict[str, Any] | None, info: ValidationInfo) -> dict[str, Any] | None:
        return None if v is None else check_json_value(v, "metadata", limits_of(info))

    @field_validator("expected_output")
    @classmethod
    def _expected_output(cls, v: Any, info: ValidationInfo) -> Any:
        return check_json_value(v, "expected_output", limits_of(info))

    @model_validator(mode="after")
    def _not_empty(self) -> ExamplePatch:
        if not (self.model_fields_set - {"reason"}):
            raise ValueError("nothing to change: give at least one of question, answer, passage, "
                             "metadata, expected_output, review_state")
        return self


class PoolPatch(_Strict):
    require_approval: StrictBool | None = Field(
        default=None, description="Whether selection waits for augmented examples' approval.")
    description: PlainText | None = Field(default=None, max_length=10_000)


class ReviewIn(_Strict):
    """Approve or reject many examples at once (all or none: an id not in the pool is a 404)."""

    ids: list[DbId] = Field(min_length=1, description="Example ids of the pool.")
    state: Decision
    reason: PlainText | None = Field(default=None, max_length=2000)

    @field_validator("ids")
    @classmethod
    def _bounded(cls, v: list[int], info: ValidationInfo) -> list[int]:
        limits = limits_of(info)
        if limits is not None and len(v) > limits.max_batch_examples:
            raise ValueError(f"at most {limits.max_batch_examples} ids at once; got {len(v)}: "
                             "split them")
        return v


class ReviewChangeOut(BaseModel):
    id: int
    previous: ReviewState
    state: ReviewState


class ReviewOut(BaseModel):
    changed: list[ReviewChangeOut] = Field(description="Examples whose state changed.")
    unchanged: list[int] = Field(description="Ids already in that state (or seeds, which keep "
                                 "theirs when asked for pending).")


class EventOut(BaseModel):
    id: int
    example_id: int | None
    actor: str = Field(description="Who: 'key <id>', 'anonymous (<address>)', 'job <id>', ...")
    action: EventAction
    changes: dict[str, Any] = Field(description='{field: {"from": old, "to": new}}')
    reason: str | None
    created_at: UTCDateTime


class EventPage(BaseModel):
    items: list[EventOut]
