"""Pydantic shapes of pools and examples, shared by the HTTP layer, importers and the CLI."""

from __future__ import annotations

import json
import re
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    ValidationInfo,
    field_validator,
    model_validator,
)

from app.domains import DEFAULT_FORMAT  # noqa: F401 - re-exported
from app.examples.limits import ContentLimits, limits_of
from app.schema_types import INT32_MAX, DbId, UTCDateTime, no_nul

Origin = Literal["seed", "augmented"]
Domain = Literal["math", "tabletop", "python"]
PromptFormat = Literal["pot", "pot_passage", "cap"]
ReviewState = Literal["seed", "pending", "approved", "rejected"]
AnswerCheck = Literal["ans", "tests"]
POOL_NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$"


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


_SURROGATE = re.compile("[\ud800-\udfff]")


def no_surrogates(value: str | None) -> str | None:
    """Lone surrogates (JSON's ``"\\ud800"``) are not text: no UTF-8 encoder (hashing, the
    database driver, the export) takes them."""
    if value is not None:
        found = _SURROGATE.search(value)
        if found is not None:
            raise ValueError(f"holds a lone surrogate (U+{ord(found.group()):04X} at "
                             f"{found.start()}); send valid Unicode text")
    return value


def plain_text(value: str | None) -> str | None:
    return no_surrogates(no_nul(value))


# Text that reaches a text column: no NUL (PostgreSQL refuses it), no lone surrogate.
PlainText = Annotated[str, AfterValidator(plain_text)]


def check_json_value(value: Any, name: str, limits: ContentLimits | None = None) -> Any:
    """A free-form JSON value a client stores (metadata, expected_output, selection_params):
    finite numbers only and valid Unicode text, so that every later read and export can write
    it back as JSON; with `limits`, nested at most EXEMPLAR_MAX_METADATA_DEPTH deep and at most
    EXEMPLAR_MAX_METADATA_BYTES as compact JSON.

    >>> check_json_value({"a": [1, {"b": "c"}]}, "metadata")
    {'a': [1, {'b': 'c'}]}
    >>> check_json_value({"a": float("nan")}, "metadata")
    Traceback (most recent call last):
    ...
    ValueError: metadata holds a number that is not finite (NaN or Infinity); JSON has none
    >>> check_json_value({"a": {"b": 1}}, "metadata", ContentLimits(100, 10, 1, 100))
    Traceback (most recent call last):
    ...
    ValueError: metadata nests deeper than 1 levels (EXEMPLAR_MAX_METADATA_DEPTH); flatten it
    """
    if limits is not None:
        limit = limits.max_metadata_depth
        depth, level = 0, [value]
        while True:
            containers = [n for n in level if isinstance(n, (dict, list, tuple))]
            if not containers:
                break
            depth += 1
            if depth > limit:
                raise ValueError(f"{name} nests deeper than {limit} levels "
                                 "(EXEMPLAR_MAX_METADATA_DEPTH); flatten it")
            level = [child for c in containers
                     for child in (c.values() if isinstance(c, dict) else c)]
    try:
        size = len(json.dumps(value, ensure_ascii=False, allow_nan=False,
                              separators=(",", ":")).encode("utf-8"))
    except UnicodeEncodeError:
        raise ValueError(f"{name} holds a lone surrogate (e.g. \"\\ud800\"); send valid "
                         "Unicode text") from None
    except ValueError:
        raise ValueError(f"{name} holds a number that is not finite (NaN or Infinity); JSON "
                         "has none") from None
    except TypeError as exc:
        raise ValueError(f"{name} is not JSON: {exc}") from None
    if limits is not None and size > limits.max_metadata_bytes:
        raise ValueError(f"{name} is {size:,} bytes as JSON; the limit is "
                         f"{limits.max_metadata_bytes:,} (EXEMPLAR_MAX_METADATA_BYTES)")
    return value


def bounded_text(value: str | None, name: str, *, required: bool,
                 limits: ContentLimits | None) -> str | None:
    if value is None:
        if required:
            raise ValueError(f"{name} is required")
        return None
    if required and not value.strip():
        raise ValueError(f"{name} must not be empty or only whitespace")
    no_nul(value)
    try:
        no_surrogates(value)
    except ValueError as exc:
        raise ValueError(f"{name} {exc}") from None
    if limits is not None and len(value) > limits.max_text_chars:
        raise ValueError(
            f"{name} has {len(value):,} characters; the limit is {limits.max_text_chars:,} "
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
    def _question(cls, v: str, info: ValidationInfo) -> str | None:
        return bounded_text(v, "question", required=True, limits=limits_of(info))

    @field_validator("answer")
    @classmethod
    def _answer(cls, v: str, info: ValidationInfo) -> str | None:
        return bounded_text(v, "answer", required=True, limits=limits_of(info))

    @field_validator("passage")
    @classmethod
    def _passage(cls, v: str | None, info: ValidationInfo) -> str | None:
        return bounded_text(v, "passage", required=False, limits=limits_of(info))

    @field_validator("metadata")
    @classmethod
    def _metadata(cls, v: dict[str, Any], info: ValidationInfo) -> dict[str, Any]:
        return check_json_value(v, "metadata", limits_of(info))

    @field_validator("expected_output")
    @classmethod
    def _expected_output(cls, v: Any, info: ValidationInfo) -> Any:
        return check_json_value(v, "expected_output", limits_of(info))


class ExampleBatchIn(Strict):
    # fail_fast: a batch is refused at its first bad example, so an invalid batch costs one
    # item's validation, not a thousand (the answer names that item and its field).
    examples: list[ExampleIn] = Field(min_length=1, fail_fast=True)

    # Before the items are validated: a batch too long is refused without looking at them.
    @field_validator("examples", mode="before")
    @classmethod
    def _batch_size(cls, v: Any, info: ValidationInfo) -> Any:
        limits = limits_of(info)
        limit = limits.max_batch_examples if limits is not None else None
        if limit is not None and isinstance(v, (list, tuple)) and len(v) > limit:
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
    description: PlainText | None = Field(default=None, max_length=10_000)
    prompt_header: PlainText | None = Field(default=None, max_length=100_000)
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

    @field_validator("selection_params")
    @classmethod
    def _selection_params(cls, v: dict[str, Any], info: ValidationInfo) -> dict[str, Any]:
        return check_json_value(v, "selection_params", limits_of(info))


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
