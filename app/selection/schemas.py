"""Request and response bodies of POST /v1/select."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

from app.core.metrics import METRIC_NAMES
from app.core.selection import STRATEGIES
from app.schema_types import NoNulText

StrategyName = Literal["scheme1", "top_k", "mmr", "fixed", "all", "auto"]
assert set(StrategyName.__args__) == set(STRATEGIES) | {"auto"}  # type: ignore[attr-defined]
STRATEGY_HELP = (
    "scheme1 (the paper), top_k, mmr, fixed (the pool's seed examples in pool order: PoT's fixed "
    "prompt), all (every example of the pool) or auto (the strategy and knobs the pool's accuracy "
    "calibration chose; fixed on a pool never calibrated). Default: auto on a calibrated pool, "
    "else scheme1.")


class Weights(BaseModel):
    """Weights of the four metrics; any left out keep the pool's (or the default) value."""

    model_config = ConfigDict(extra="forbid")
    relevance: float | None = Field(default=None, strict=True)
    concept: float | None = Field(default=None, strict=True)
    complexity: float | None = Field(default=None, strict=True)
    similarity: float | None = Field(default=None, strict=True)


class SelectKnobs(BaseModel):
    """The knobs of a selection, any left out keep the pool's (or the service's) value; the
    body of /v1/select adds the pool, question and strategy, /v1/solve takes them as `select`."""

    model_config = ConfigDict(extra="forbid")

    max_examples: int | None = Field(default=None, strict=True, ge=1, le=1000, description="Upper bound on |C|.")
    exact_k: int | None = Field(default=None, strict=True, ge=1, le=1000,
                                description="Return exactly k examples: no epsilon stop (pruning still applies).")
    weights: Weights | None = Field(default=None, description="Metric weights w.")
    epsilon: float | None = Field(default=None, strict=True, ge=0, le=100, description="Convergence threshold.")
    delta: float | None = Field(default=None, strict=True, ge=0, le=2, description="Acceptable redundancy difference.")
    candidates: int | None = Field(default=None, strict=True, ge=1, le=10_000,
                                   description="K: size of the candidate set C' (top-K by relevance).")
    token_budget: int | None = Field(default=None, strict=True, ge=0, le=10_000_000,
                                     description="Upper bound on the rendered prompt's tokens (approximate count).")
    mmr_lambda: float | None = Field(default=None, strict=True, ge=0, le=1, description="Relevance/diversity trade-off for mmr.")
    order: Literal["best_last", "best_first", "pool"] | None = Field(
        default=None, description="Prompt order: best_last puts the best example right before the question; "
        "pool keeps the chosen examples in pool order, so questions that share examples share the prompt's "
        "opening (a server's prefix cache reuses it); fixed and all keep pool order.")

    def overrides(self) -> dict:
        out = {k: getattr(self, k) for k in ("max_examples", "exact_k", "epsilon", "delta", "candidates",
                                             "token_budget", "mmr_lambda")}
        if self.weights is not None:
            w = {k: v for k, v in self.weights.model_dump().items() if v is not None}
            out["weights"] = w or None
        return out


class SelectIn(SelectKnobs):
    pool: str = Field(min_length=1, max_length=100, description="Name of the pool to select from.")
    question: NoNulText = Field(min_length=1, max_length=100_000, description="The test question.")
    passage: NoNulText | None = Field(default=None, max_length=100_000,
                                description="Context of the question (SVAMP passage, CaP `objects = [...]`).")
    strategy: StrategyName | None = Field(default=None, description=STRATEGY_HELP)

    @field_validator("question")
    @classmethod
    def _not_blank(cls, v: str) -> str:
        if not v.strip():
            raise ValueError("must not be blank")
        return v


class MetricsOut(BaseModel):
    relevance: float
    concept: float
    complexity: float
    similarity: float


class ChosenOut(BaseModel):
    id: int
    position: int = Field(description="0-based position in the prompt.")
    question: str
    answer: str
    passage: str | None
    origin: str
    score: float = Field(description="w . m")
    metrics: MetricsOut


class TraceStepOut(BaseModel):
    iteration: int
    chosen: int | None = Field(description="Example id moved into C this iteration.")
    score: float | None
    pruned: int | None = Field(description="Example id removed from C as redundant.")
    redundancy: list[float] | None = Field(description="[R0, R1] when computed.")
    skipped_over_budget: list[int]
    stop: str | None


class ParamsOut(BaseModel):
    weights: dict[str, float]
    epsilon: float
    delta: float
    candidates: int
    max_examples: int
    exact_k: int | None
    token_budget: int | None
    mmr_lambda: float


class SelectOut(BaseModel):
    pool: str
    strategy: str = Field(description="The strategy asked for (auto when the default was auto).")
    strategy_used: str = Field(default="", description="The strategy that selected the examples "
                               "(auto's calibrated choice, else the one asked for).")
    why: str | None = Field(default=None, description="auto: why this strategy (the calibration's "
                            "paired evidence, or that the pool was never calibrated).")
    examples: list[ChosenOut] = Field(description="Chosen examples in prompt order.")
    prompt: str = Field(description="The few-shot prompt in the pool's format, ending with the open question.")
    prompt_tokens: int
    params: ParamsOut = Field(description="The parameters in effect (defaults <- pool <- request).")
    trace: list[TraceStepOut]
    stop_reason: str
    candidates: int
    llm_calls: int = Field(description="LLM calls this request made (0 when the features were cached).")
    concepts: str | None = Field(description="The question's LLM concept list.")
    rough_answer: str | None = Field(description="The LLM's zero-shot rough answer.")
    llm_errors: list[str]
    timings_ms: dict[str, float]
    feature_cached_calls: int = Field(
        default=0, description="Feature calls the LLM cache answered (0 when this process had "
        "the question's features already).")
    feature_prompt_tokens: int = Field(default=0, description="Prompt tokens of the feature calls.")
    feature_completion_tokens: int = Field(default=0, description="Completion tokens of the "
                                           "feature calls.")
    domain: str = Field(default="math", description="The pool's domain.")
    prompt_format: str = Field(default="pot", description="The pool's prompt format.")


METRIC_FIELDS = METRIC_NAMES
