"""Pydantic shapes of pools and examples, shared by the HTTP layer, importers and the CLI."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, field_validator, model_validator

from app.config import get_settings
from app.domains import DEFAULT_FORMAT  # noqa: F401 - re-exported
from app.schema_types import INT32_MAX, DbId, NoNulText, UTCDateTime, no_nul

Origin = Literal["seed", "augmented"]
Domain = Literal["math", "tabletop", "python"]
PromptFormat = Literal["pot", "pot_passage", "cap"]
ReviewState = Literal["seed", "pending", "approved", "rejected"]
AnswerCheck = Literal["ans", "tests"]
POOL_NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$"


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


def _bounded_text(value: str | None, name: str, *, required: bool) -> str | None:
    if value is None:
        if required:
            raise ValueError(f"{name} is required")
        return None
    if required and not value.strip():
        raise ValueError(f"{name} must not be empty or only whitespace")
    no_nul(value)
    limit = get_settings().max_text_chars
    if len(value) > limit:
        raise ValueError(
            f"{name} has {len(value):,} characters; the limit is {limit:,} "
            "(EXEMPLAR_MAX_TEXT_CHARS)"
        )
    return value


class ExampleIn(Strict):
    question: str = Field(description="The question (for CaP: context line + instruction).")
    answer: str = Field(description="The answer: code (PoT sets `ans`; CaP calls robot API).")
    passage: str | None = Field(default=None, description="Optional passage/context (SVAMP).")
    metadata: dict[str, Any] = Field(default_factory=dict)
    origin: Origin = "seed"
    parent_id: DbId | None = None
    stage: int | None = Field(default=None, ge=1, le=3, strict=True)
    iteration: int | None = Field(default=None, ge=0, le=INT32_MAX, strict=True)
    expected_output: Any = None

    @field_validator("question")
    @classmethod
    def _question(cls, v: str) -> str:
        return _bounded_text(v, "question", required=True)

    @field_validator("answer")
    @classmethod
    def _answer(cls, v: str) -> str:
        return _bounded_text(v, "answer", required=True)

    @field_validator("passage")
    @classmethod
    def _passage(cls, v: str | None) -> str | None:
        return _bounded_text(v, "passage", required=False)


class ExampleBatchIn(Strict):
    examples: list[ExampleIn] = Field(min_length=1)

    @field_validator("examples")
    @classmethod
    def _batch_size(cls, v: list[ExampleIn]) -> list[ExampleIn]:
        limit = get_settings().max_batch_examples
        if len(v) > limit:
            raise ValueError(f"a batch holds at most {limit} examples; got {len(v)}: split it")
        return v


class EmbeddingInfo(BaseModel):
    model: str
    dim: int
    question: list[float] | None = None
    answer: list[float] | None = None


class ExampleOut(BaseModel):
    id: int
    pool: str
    question: str
    answer: str
    passage: str | None
    metadata: dict[str, Any]
    origin: Origin
    parent_id: int | None
    stage: int | None
    iteration: int | None
    complexity: int
    concepts: str | None
    expected_output: Any
    embedding: EmbeddingInfo
    created_at: UTCDateTime
    review_state: ReviewState = Field(
        default="seed", description="seed (imported or added as a seed), pending (augmented, not "
        "reviewed), approved or rejected; a pool with require_approval selects seed and approved "
        "examples only, any pool leaves rejected ones out")


class DuplicateOut(BaseModel):
    index: int = Field(description="Position of the duplicate in the submitted batch.")
    existing_id: int | None = Field(description="The example it duplicates (None: an earlier "
                                    "item of the same batch).")


class AddExamplesOut(BaseModel):
    created: list[ExampleOut]
    duplicates: list[DuplicateOut]


class PoolIn(Strict):
    name: str = Field(pattern=POOL_NAME_PATTERN, description="Letters, digits, _ . - (max 100).")
    domain: Domain
    prompt_format: PromptFormat | None = Field(
        default=None, description="Default: pot for math, cap for tabletop.")
    description: NoNulText | None = Field(default=None, max_length=10_000)
    prompt_header: NoNulText | None = Field(default=None, max_length=100_000)
    selection_params: dict[str, Any] = Field(default_factory=dict)
    require_approval: StrictBool = Field(
        default=False, description="Augmented examples are selected only once approved "
        "(PATCH the example or POST /v1/pools/{name}/review).")
    answer_check: AnswerCheck | None = Field(
        default=None, description="python pools: what checks an answer, its expected `ans` "
        "(expected_output, the default) or its tests (metadata.tests, run after the program). "
        "Only for the python domain.")

    @model_validator(mode="after")
    def _check_fits_domain(self) -> PoolIn:
        if self.domain == "python":
            self.answer_check = self.answer_check or "ans"
        elif self.answer_check is not None:
            raise ValueError(f"answer_check is for python pools; a {self.domain} pool checks "
                             "its answers by its domain (leave answer_check out)")
        return self


class PoolOut(BaseModel):
    name: str
    domain: str
    prompt_format: str
    description: str | None
    prompt_header: str | None
    selection_params: dict[str, Any]
    example_count: int
    embedding_model: str | None = Field(
        default=None, description="The encoder the pool's vectors were made with (null until "
        "its first write); another encoder's writes and selections get 409 until a reembed")
    embedding_dim: int | None = None
    created_at: UTCDateTime
    require_approval: bool = False
    answer_check: AnswerCheck | None = None
    review_counts: dict[str, int] = Field(
        default_factory=dict, description="Examples by review state (seed, pending, approved, "
        "rejected); states with none are left out.")


class PoolList(BaseModel):
    items: list[PoolOut]


class ExamplePage(BaseModel):
    items: list[ExampleOut]
    next_cursor: str | None


class ImportRejectOut(BaseModel):
    where: str = Field(description="The record's place in the file: 'line 3', 'item 0', ...")
    question: str
    reason: str = Field(description="Why the answer failed the pool's domain check.")


class ImportOut(BaseModel):
    format: str
    records: int
    created: int = Field(description="Examples stored (with dry_run: that would be stored).")
    duplicates: int
    header_set: bool
    rejected: list[ImportRejectOut] = Field(
        default_factory=list, description="Records whose answer failed the domain check (math: "
        "runs and sets ans; tabletop: parses; python: the pool's answer_check); not stored.")
    dry_run: bool = False
