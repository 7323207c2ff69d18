"""Request and response bodies of POST /v1/solve (also the `solve` job's payload and result)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from app.core import pot
from app.core.solve import MAX_RETRIES, MAX_SAMPLES
from app.selection.schemas import STRATEGY_HELP, SelectKnobs, StrategyName

StepName = Literal["features", "generation", "retry", "execution"]


class SolveIn(BaseModel):
    """One question to a checked answer: select, prompt, generate, run, retry on failure."""

    model_config = ConfigDict(extra="forbid")

    pool: str = Field(min_length=1, max_length=100, description="Name of the pool whose examples prompt the LLM.")
    question: str | None = Field(
        default=None, max_length=100_000,
        description="The question (math), or the instruction for a tabletop scene (a whole CaP query "
        "`objects = [...]\\n# ...` is taken as it is). With a task, leave it out: the task's query is used.")
    passage: str | None = Field(default=None, max_length=100_000, description="Context of the question (SVAMP).")
    task: dict[str, Any] | None = Field(
        default=None, description="Tabletop: a task {template, attributes?, seed?}; its scene is sampled, its "
        "query `objects = [...]\\n# <instruction>.` is the question and its check decides success.")
    scene: dict[str, Any] | None = Field(
        default=None, description='Tabletop: an explicit scene {"objects": [...], "seed"?} (no check).')
    strategy: StrategyName | None = Field(default=None, description=STRATEGY_HELP)
    select: SelectKnobs | None = Field(default=None, description="The /v1/select knobs (weights, epsilon, ...).")
    retries: int = Field(
        default=0, ge=0, le=MAX_RETRIES,
        description="Tries after the first: a program that crashes, times out, sets no `ans` or (with a "
        "task) fails its check goes back to the LLM with its error.")
    samples: int = Field(
        default=1, ge=1, le=MAX_SAMPLES,
        description="Self-consistency (PoT): programs sampled at `temperature`, each with its own "
        "`retries`; the answer is the majority over the samples whose program ran (ties: the "
        "answer that came first). 1: one greedy program.")
    temperature: float | None = Field(
        default=None, ge=0, le=2,
        description="Sampling temperature; default 0 for one sample, "
        f"{pot.SAMPLE_TEMPERATURE:g} (PoT's) for several.")
    seed: int = Field(default=0, ge=0, le=2**31 - 1, strict=True,
                      description="Samples: sample i is drawn with seed + i (and cached under it), "
                      "so the same request gives the same samples; change it for fresh ones.")
    max_tokens: int | None = Field(default=None, ge=1, le=4096,
                                   description="Completion limit per try (default: the pool format's).")
    expected: float | bool | str | list[Any] | dict[str, Any] | None = Field(
        default=None, description="Math: the gold answer; the response then has `correct` (never "
        "retried on). Python pools: the expected `ans`, any JSON value (compared as a whole).")
    use_abs: bool = Field(default=False, description="Math: compare abs(ans), as PoT does for SVAMP.")
    timeout_s: float | None = Field(default=None, gt=0, le=600,
                                    description="Per program run (default: the sandbox's / the tabletop's).")

    @field_validator("question")
    @classmethod
    def _not_blank(cls, v: str | None) -> str | None:
        if v is not None and not v.strip():
            raise ValueError("must not be blank")
        return v

    @model_validator(mode="after")
    def _one_scene_source(self) -> SolveIn:
        if self.scene is not None and self.task is not None:
            raise ValueError("give either `scene` or `task`, not both (a task samples its own scene)")
        if self.samples > 1 and self.temperature == 0:
            raise ValueError("samples > 1 needs temperature > 0: greedy samples are all the same program")
        return self

    @property
    def sampling_temperature(self) -> float:
        return pot.temperature(self.samples, self.temperature)


class ExampleUsed(BaseModel):
    id: int
    position: int = Field(description="0-based position in the prompt.")
    question: str
    passage: str | None = None
    origin: str


class StepOut(BaseModel):
    """One step's cost, from the LLM layer's accounting (server-counted tokens)."""

    step: StepName
    attempt: int = Field(description="The try the step belongs to (0 for features).")
    sample: int = Field(default=1, description="The sample the step belongs to (1-based).")
    llm_calls: int = Field(description="Calls that reached the LLM (not the cache).")
    cached_calls: int = Field(description="Calls answered from the LLM cache.")
    prompt_tokens: int
    completion_tokens: int
    seconds: float = Field(description="Wall time of the step.")


class RenderRef(BaseModel):
    name: str
    url: str | None = Field(default=None, description="GET it for the PNG (set when the solve ran as a job).")


class TryOut(BaseModel):
    attempt: int = Field(description="1 for the first try (of its sample).")
    sample: int = Field(default=1, description="The sample this try belongs to (1-based).")
    code: str = Field(description="The program the LLM wrote.")
    prompt_added: str | None = Field(
        default=None, description="Retries: what the follow-up added after `prompt` (each failed program, "
        "its `# Error: ...` line and a fresh start of the answer).")
    prompt_tokens: int
    completion_tokens: int
    cached: bool = Field(description="The completion came from the LLM cache.")
    finish_reason: str | None = None
    failure: str | None = Field(description="Why this try is not an answer (null: it is).")
    ans: Any = Field(default=None, description="Math: `ans` as PoT normalises it.")
    stdout: str = ""
    error: dict[str, Any] | None = Field(default=None, description="The program's error: type, message, line.")
    correct: bool | None = Field(default=None, description="Math, with `expected`.")
    success: bool | None = Field(default=None, description="Tabletop: the task's check (null without a task).")
    episode: dict[str, Any] | None = Field(
        default=None, description="Tabletop: the episode (actions, final_poses, child_calls, duration_ms, ...).")
    renders: list[RenderRef] = Field(default_factory=list)


class SelectionSummary(BaseModel):
    stop_reason: str
    candidates: int
    concepts: str | None
    rough_answer: str | None
    llm_errors: list[str]
    timings_ms: dict[str, float]


class Totals(BaseModel):
    llm_calls: int
    cached_calls: int
    prompt_tokens: int
    completion_tokens: int
    seconds: float


class VoteGroup(BaseModel):
    ans: Any = Field(description="The answer (as its first sample gave it).")
    samples: list[int] = Field(description="The samples that gave it (1-based).")


class VoteOut(BaseModel):
    """PoT's self-consistency: the samples whose program ran vote with their answer."""

    samples: int = Field(description="Samples drawn.")
    voted: int = Field(description="Samples whose last try ran to an answer (the others have no vote).")
    chosen_sample: int | None = Field(description="The sample whose answer won (its first; null: no "
                                      "sample had an answer, the last sample is reported).")
    temperature: float
    groups: list[VoteGroup] = Field(description="Answers by votes, most first; ties: first seen first.")


class SolveOut(BaseModel):
    pool: str
    domain: str
    strategy: str = Field(description="The strategy asked for (auto when the default was auto).")
    strategy_used: str = Field(default="", description="The strategy that selected the examples.")
    why: str | None = Field(default=None, description="auto: why this strategy.")
    model: str = Field(description="The LLM that wrote the code.")
    question: str = Field(description="The question as the prompt ends with it (tabletop: the CaP query).")
    passage: str | None = None
    ok: bool = Field(description="The last try's program ran to an answer (math) or without error and, with "
                     "a task, passed its check.")
    ans: Any = Field(default=None, description="Math: the last try's `ans`.")
    correct: bool | None = Field(default=None, description="Math, with `expected`: the last try's answer is right.")
    success: bool | None = Field(default=None, description="Tabletop: the last try's verdict (null without a task).")
    error: dict[str, Any] | None = Field(default=None, description="The last try's error.")
    code: str = Field(description="The last try's program.")
    renders: list[RenderRef] = Field(default_factory=list, description="Tabletop: the last try's images.")
    tries: list[TryOut]
    examples: list[ExampleUsed] = Field(description="The examples in the prompt, in prompt order.")
    prompt: str = Field(description="The few-shot prompt of the first try.")
    prompt_tokens: int = Field(description="The first try's prompt as the LLM counted it.")
    selection: SelectionSummary
    steps: list[StepOut] = Field(description="features, then per try generation (or retry) and execution.")
    totals: Totals
    vote: VoteOut | None = Field(default=None, description="With samples > 1: the vote; the top-level "
                                 "answer fields are then the winning sample's last try.")
    job_id: str | None = Field(default=None, description="Set when the solve ran as a job.")
