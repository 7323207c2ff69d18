"""The request and response bodies of the exemplar API, generated from openapi.yaml by
clients/python/scripts/generate_models.py: do not edit by hand."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import AwareDatetime, BaseModel, ConfigDict, Field


class AliveOut(BaseModel):
    status: Annotated[Literal["ok"], Field(title="Status")]


class AugmentIn(BaseModel):
    model_config = ConfigDict(
        extra="forbid",
    )
    pool: Annotated[
        str, Field(description="The pool whose examples to augment", title="Pool")
    ]
    example_ids: Annotated[
        list[int] | None,
        Field(
            description="Augment these examples (default: every example of origin seed)",
            title="Example Ids",
        ),
    ] = None
    stages: Annotated[
        list[Literal[1, 2, 3]] | None,
        Field(
            description="1: rephrase; 2: answer from other examples; 3: modify the answer and write its question",
            title="Stages",
        ),
    ] = [1, 2, 3]
    iterations: Annotated[
        int | None,
        Field(
            description="Stage 3 iterations T, each building on the last (at most EXEMPLAR_AUGMENT_MAX_ITERATIONS)",
            title="Iterations",
        ),
    ] = 1
    retries: Annotated[
        int | None,
        Field(
            description="Tries after the first, per stage and iteration (at most EXEMPLAR_AUGMENT_MAX_RETRIES)",
            title="Retries",
        ),
    ] = 2


class BatchQuestion(BaseModel):
    model_config = ConfigDict(
        extra="forbid",
    )
    question: Annotated[str, Field(description="The test question.", title="Question")]
    passage: Annotated[
        str | None,
        Field(
            description="Context of the question (SVAMP passage, CaP `objects = [...]`).",
            title="Passage",
        ),
    ] = None


class CacheOut(BaseModel):
    entries: Annotated[
        int, Field(description="Completions stored in llm_cache", title="Entries")
    ]
    hits: Annotated[
        int,
        Field(
            description="Times a stored completion was served instead of a call",
            title="Hits",
        ),
    ]


class DuplicateOut(BaseModel):
    index: Annotated[
        int,
        Field(
            description="Position of the duplicate in the submitted batch.",
            title="Index",
        ),
    ]
    existing_id: Annotated[
        int | None,
        Field(
            description="The example it duplicates (None: an earlier item of the same batch).",
            title="Existing Id",
        ),
    ]


class EmbeddingInfo(BaseModel):
    model: Annotated[str, Field(title="Model")]
    dim: Annotated[int, Field(title="Dim")]
    question: Annotated[list[float] | None, Field(title="Question")] = None
    answer: Annotated[list[float] | None, Field(title="Answer")] = None


class EventOut(BaseModel):
    id: Annotated[int, Field(title="Id")]
    example_id: Annotated[int | None, Field(title="Example Id")]
    actor: Annotated[
        str,
        Field(
            description="Who: 'key <id>', 'anonymous (<address>)', 'job <id>', ...",
            title="Actor",
        ),
    ]
    action: Annotated[
        Literal[
            "created", "edited", "approved", "rejected", "pending", "seed", "deleted"
        ],
        Field(title="Action"),
    ]
    changes: Annotated[
        dict[str, Any],
        Field(description='{field: {"from": old, "to": new}}', title="Changes"),
    ]
    reason: Annotated[str | None, Field(title="Reason")]
    created_at: Annotated[AwareDatetime, Field(title="Created At")]


class EventPage(BaseModel):
    items: Annotated[list[EventOut], Field(title="Items")]


class ExampleIn(BaseModel):
    model_config = ConfigDict(
        extra="forbid",
    )
    question: Annotated[
        str,
        Field(
            description="The question (for CaP: context line + instruction).",
            title="Question",
        ),
    ]
    answer: Annotated[
        str,
        Field(
            description="The answer: code (PoT sets `ans`; CaP calls robot API).",
            title="Answer",
        ),
    ]
    passage: Annotated[
        str | None,
        Field(description="Optional passage/context (SVAMP).", title="Passage"),
    ] = None
    metadata: Annotated[dict[str, Any] | None, Field(title="Metadata")] = None
    origin: Annotated[Literal["seed", "augmented"] | None, Field(title="Origin")] = (
        "seed"
    )
    parent_id: Annotated[int | None, Field(title="Parent Id")] = None
    stage: Annotated[int | None, Field(title="Stage")] = None
    iteration: Annotated[int | None, Field(title="Iteration")] = None
    expected_output: Annotated[Any | None, Field(title="Expected Output")] = None


class ExampleOut(BaseModel):
    id: Annotated[int, Field(title="Id")]
    pool: Annotated[str, Field(title="Pool")]
    question: Annotated[str, Field(title="Question")]
    answer: Annotated[str, Field(title="Answer")]
    passage: Annotated[str | None, Field(title="Passage")]
    metadata: Annotated[dict[str, Any], Field(title="Metadata")]
    origin: Annotated[Literal["seed", "augmented"], Field(title="Origin")]
    parent_id: Annotated[int | None, Field(title="Parent Id")]
    stage: Annotated[int | None, Field(title="Stage")]
    iteration: Annotated[int | None, Field(title="Iteration")]
    complexity: Annotated[int, Field(title="Complexity")]
    concepts: Annotated[str | None, Field(title="Concepts")]
    expected_output: Annotated[Any, Field(title="Expected Output")]
    embedding: EmbeddingInfo
    created_at: Annotated[AwareDatetime, Field(title="Created At")]
    review_state: Annotated[
        Literal["seed", "pending", "approved", "rejected"] | None,
        Field(
            description="seed (imported or added as a seed), pending (augmented, not reviewed), approved or rejected; a pool with require_approval selects seed and approved examples only, any pool leaves rejected ones out",
            title="Review State",
        ),
    ] = "seed"


class ExamplePage(BaseModel):
    items: Annotated[list[ExampleOut], Field(title="Items")]
    next_cursor: Annotated[str | None, Field(title="Next Cursor")]


class ExamplePatch(BaseModel):
    """
    Fields to change; those left out stay. A changed question, passage or answer is
    embedded again; a changed answer, expected_output or metadata is checked again against the
    pool's domain (a failing check is a 422 and nothing changes).
    """

    model_config = ConfigDict(
        extra="forbid",
    )
    question: Annotated[str | None, Field(title="Question")] = None
    answer: Annotated[str | None, Field(title="Answer")] = None
    passage: Annotated[
        str | None,
        Field(description="An empty string removes the passage.", title="Passage"),
    ] = None
    metadata: Annotated[
        dict[str, Any] | None,
        Field(description="Replaces the metadata.", title="Metadata"),
    ] = None
    expected_output: Annotated[Any | None, Field(title="Expected Output")] = None
    review_state: Annotated[
        Literal["seed", "pending", "approved", "rejected"] | None,
        Field(
            description="approved or rejected; pending for an augmented example, seed for a seed example",
            title="Review State",
        ),
    ] = None
    reason: Annotated[
        str | None,
        Field(description="Why (kept in the example's history).", title="Reason"),
    ] = None


class ExampleUsed(BaseModel):
    id: Annotated[int, Field(title="Id")]
    position: Annotated[
        int, Field(description="0-based position in the prompt.", title="Position")
    ]
    question: Annotated[str, Field(title="Question")]
    passage: Annotated[str | None, Field(title="Passage")] = None
    origin: Annotated[str, Field(title="Origin")]


class ExecuteError(BaseModel):
    type: Annotated[
        str,
        Field(
            description="the exception's name, or Timeout, OutputLimitExceeded, SandboxViolation, Killed, Crashed, SandboxError",
            title="Type",
        ),
    ]
    message: Annotated[str, Field(title="Message")]
    line: Annotated[
        int | None, Field(description="line in the program, when known", title="Line")
    ] = None


class ExecuteIn(BaseModel):
    model_config = ConfigDict(
        extra="forbid",
    )
    kind: Annotated[
        Literal["python"],
        Field(
            description='"python": a program that sets `ans`, run in the sandbox',
            title="Kind",
        ),
    ] = "python"
    code: Annotated[str, Field(description="the program", title="Code")]
    timeout_s: Annotated[
        float | None,
        Field(
            description="wall-clock limit in seconds (default 5, as PoT)",
            title="Timeout S",
        ),
    ] = None
    expected: Annotated[
        float | bool | str | None,
        Field(
            description="the gold answer; when given, the response has `correct`",
            title="Expected",
        ),
    ] = None
    rel_tol: Annotated[
        float | None,
        Field(description="also accept answers this relatively close", title="Rel Tol"),
    ] = None
    use_abs: Annotated[
        bool | None,
        Field(description="compare abs(ans), as PoT does for SVAMP", title="Use Abs"),
    ] = False


class ExecuteOut(BaseModel):
    ans: Annotated[
        Any,
        Field(
            description="`ans` normalised as PoT's floatify_ans (float, str, bool, null)",
            title="Ans",
        ),
    ]
    stdout: Annotated[str, Field(title="Stdout")]
    error: Annotated[
        ExecuteError | None, Field(description="null when the program finished")
    ]
    duration_ms: Annotated[
        float, Field(description="the program's own run time", title="Duration Ms")
    ]
    correct: Annotated[
        bool | None, Field(description="only when `expected` was sent", title="Correct")
    ] = None


class FieldErrorOut(BaseModel):
    field: Annotated[
        str,
        Field(
            description="Dotted path of the offending value, e.g. examples.0.question",
            title="Field",
        ),
    ]
    message: Annotated[str, Field(title="Message")]
    type: Annotated[
        str | None,
        Field(
            description="pydantic's error type, e.g. missing, int_type", title="Type"
        ),
    ]


class ImportRejectOut(BaseModel):
    where: Annotated[
        str,
        Field(
            description="The record's place in the file: 'line 3', 'item 0', ...",
            title="Where",
        ),
    ]
    question: Annotated[str, Field(title="Question")]
    reason: Annotated[
        str,
        Field(
            description="Why the answer failed the pool's domain check.", title="Reason"
        ),
    ]


class JobAttemptOut(BaseModel):
    """
    One attempt at the job: retry (a retryable failure, queued again), released (handed back
    at a worker's shutdown, not counted), lease_expired (its worker stopped heartbeating).
    """

    attempt: Annotated[int, Field(title="Attempt")]
    worker_id: Annotated[str | None, Field(title="Worker Id")] = None
    outcome: Annotated[
        Literal[
            "running",
            "succeeded",
            "failed",
            "retry",
            "cancelled",
            "released",
            "lease_expired",
        ],
        Field(title="Outcome"),
    ]
    error: Annotated[dict[str, Any] | None, Field(title="Error")] = None
    started_at: Annotated[AwareDatetime | None, Field(title="Started At")] = None
    finished_at: Annotated[AwareDatetime | None, Field(title="Finished At")] = None


class JobImageRef(BaseModel):
    name: Annotated[str, Field(title="Name")]
    url: Annotated[str, Field(description="GET it for the PNG", title="Url")]


class JobOut(BaseModel):
    id: Annotated[str, Field(title="Id")]
    kind: Annotated[str, Field(title="Kind")]
    status: Annotated[
        Literal["queued", "running", "succeeded", "failed", "cancelled"],
        Field(title="Status"),
    ]
    progress: Annotated[dict[str, Any] | None, Field(title="Progress")] = None
    result: Annotated[
        dict[str, Any] | None,
        Field(
            description="The handler's result; for tabletop: success, error, actions, final_poses, … (see docs of app.tabletop.jobs)",
            title="Result",
        ),
    ] = None
    error: Annotated[
        dict[str, Any] | None,
        Field(
            description="Why the job failed: type, message (and traceback)",
            title="Error",
        ),
    ] = None
    attempts: Annotated[int, Field(title="Attempts")]
    max_attempts: Annotated[int, Field(title="Max Attempts")]
    cancel_requested: Annotated[bool, Field(title="Cancel Requested")]
    images: Annotated[list[JobImageRef] | None, Field(title="Images")] = None
    created_at: Annotated[AwareDatetime | None, Field(title="Created At")] = None
    started_at: Annotated[AwareDatetime | None, Field(title="Started At")] = None
    finished_at: Annotated[AwareDatetime | None, Field(title="Finished At")] = None
    not_before: Annotated[
        AwareDatetime | None,
        Field(
            description="Queued after a retryable failure: not run before this time (EXEMPLAR_JOB_RETRY_BACKOFF_S)",
            title="Not Before",
        ),
    ] = None
    history: Annotated[
        list[JobAttemptOut] | None,
        Field(
            description="Every attempt so far, oldest first (a retried job keeps the attempts before its retry)",
            title="History",
        ),
    ] = None


class JobSummary(BaseModel):
    """
    A job in a listing: its state, without payload, result or images (GET the job for them).
    """

    id: Annotated[str, Field(title="Id")]
    kind: Annotated[str, Field(title="Kind")]
    status: Annotated[
        Literal["queued", "running", "succeeded", "failed", "cancelled"],
        Field(title="Status"),
    ]
    progress: Annotated[dict[str, Any] | None, Field(title="Progress")] = None
    attempts: Annotated[int, Field(title="Attempts")]
    max_attempts: Annotated[int, Field(title="Max Attempts")]
    cancel_requested: Annotated[bool, Field(title="Cancel Requested")]
    created_at: Annotated[AwareDatetime | None, Field(title="Created At")] = None
    started_at: Annotated[AwareDatetime | None, Field(title="Started At")] = None
    finished_at: Annotated[AwareDatetime | None, Field(title="Finished At")] = None


class KeyIn(BaseModel):
    model_config = ConfigDict(
        extra="forbid",
    )
    scope: Annotated[
        Literal["read", "write", "admin"],
        Field(
            description="read: GET; write: read and changes; admin: write and key management",
            title="Scope",
        ),
    ]
    name: Annotated[
        str | None, Field(description="who or what uses it", title="Name")
    ] = ""


class KeyOut(BaseModel):
    id: Annotated[
        str,
        Field(
            description="the key's id (its visible prefix); revoke with it", title="Id"
        ),
    ]
    name: Annotated[str, Field(title="Name")]
    scope: Annotated[str, Field(title="Scope")]
    created_at: Annotated[AwareDatetime | None, Field(title="Created At")]
    revoked_at: Annotated[AwareDatetime | None, Field(title="Revoked At")] = None


class MetricsOut(BaseModel):
    relevance: Annotated[float, Field(title="Relevance")]
    concept: Annotated[float, Field(title="Concept")]
    complexity: Annotated[float, Field(title="Complexity")]
    similarity: Annotated[float, Field(title="Similarity")]


class NewKeyOut(BaseModel):
    id: Annotated[
        str,
        Field(
            description="the key's id (its visible prefix); revoke with it", title="Id"
        ),
    ]
    name: Annotated[str, Field(title="Name")]
    scope: Annotated[str, Field(title="Scope")]
    created_at: Annotated[AwareDatetime | None, Field(title="Created At")]
    revoked_at: Annotated[AwareDatetime | None, Field(title="Revoked At")] = None
    key: Annotated[
        str,
        Field(
            description="the key itself: shown this once, only its hash is kept",
            title="Key",
        ),
    ]


class ParamsOut(BaseModel):
    weights: Annotated[dict[str, float], Field(title="Weights")]
    epsilon: Annotated[float, Field(title="Epsilon")]
    delta: Annotated[float, Field(title="Delta")]
    candidates: Annotated[int, Field(title="Candidates")]
    max_examples: Annotated[int, Field(title="Max Examples")]
    exact_k: Annotated[int | None, Field(title="Exact K")]
    token_budget: Annotated[int | None, Field(title="Token Budget")]
    mmr_lambda: Annotated[float, Field(title="Mmr Lambda")]


class PoolIn(BaseModel):
    model_config = ConfigDict(
        extra="forbid",
    )
    name: Annotated[
        str, Field(description="Letters, digits, _ . - (max 100).", title="Name")
    ]
    domain: Annotated[Literal["math", "tabletop", "python"], Field(title="Domain")]
    prompt_format: Annotated[
        Literal["pot", "pot_passage", "cap"] | None,
        Field(
            description="Default: pot for math, cap for tabletop.",
            title="Prompt Format",
        ),
    ] = None
    description: Annotated[str | None, Field(title="Description")] = None
    prompt_header: Annotated[str | None, Field(title="Prompt Header")] = None
    selection_params: Annotated[
        dict[str, Any] | None, Field(title="Selection Params")
    ] = None
    require_approval: Annotated[
        bool | None,
        Field(
            description="Augmented examples are selected only once approved (PATCH the example or POST /v1/pools/{name}/review).",
            title="Require Approval",
        ),
    ] = False
    answer_check: Annotated[
        Literal["ans", "tests"] | None,
        Field(
            description="python pools: what checks an answer, its expected `ans` (expected_output, the default) or its tests (metadata.tests, run after the program). Only for the python domain.",
            title="Answer Check",
        ),
    ] = None


class PoolOut(BaseModel):
    name: Annotated[str, Field(title="Name")]
    domain: Annotated[str, Field(title="Domain")]
    prompt_format: Annotated[str, Field(title="Prompt Format")]
    description: Annotated[str | None, Field(title="Description")]
    prompt_header: Annotated[str | None, Field(title="Prompt Header")]
    selection_params: Annotated[dict[str, Any], Field(title="Selection Params")]
    example_count: Annotated[int, Field(title="Example Count")]
    embedding_model: Annotated[
        str | None,
        Field(
            description="The encoder the pool's vectors were made with (null until its first write); another encoder's writes and selections get 409 until a reembed",
            title="Embedding Model",
        ),
    ] = None
    embedding_dim: Annotated[int | None, Field(title="Embedding Dim")] = None
    created_at: Annotated[AwareDatetime, Field(title="Created At")]
    require_approval: Annotated[bool | None, Field(title="Require Approval")] = False
    answer_check: Annotated[
        Literal["ans", "tests"] | None, Field(title="Answer Check")
    ] = None
    review_counts: Annotated[
        dict[str, int] | None,
        Field(
            description="Examples by review state (seed, pending, approved, rejected); states with none are left out.",
            title="Review Counts",
        ),
    ] = None


class PoolPatch(BaseModel):
    model_config = ConfigDict(
        extra="forbid",
    )
    require_approval: Annotated[
        bool | None,
        Field(
            description="Whether selection waits for augmented examples' approval.",
            title="Require Approval",
        ),
    ] = None
    description: Annotated[str | None, Field(title="Description")] = None


class ReadyOut(BaseModel):
    status: Annotated[Literal["ready", "not ready"], Field(title="Status")]
    checks: Annotated[
        dict[str, dict[str, Any]],
        Field(
            description="Each component: {ok: bool, ...} (database, embedder, llm with the endpoint this process calls, sandbox)",
            title="Checks",
        ),
    ]
    workers: Annotated[
        list[dict[str, Any]] | None,
        Field(
            description="Workers seen lately: id, host, pid, kinds, concurrency, llm_endpoint, seen_s_ago",
            title="Workers",
        ),
    ] = None


class RenderRef(BaseModel):
    name: Annotated[str, Field(title="Name")]
    url: Annotated[
        str | None,
        Field(
            description="GET it for the PNG (set when the solve ran as a job).",
            title="Url",
        ),
    ] = None


class ReviewChangeOut(BaseModel):
    id: Annotated[int, Field(title="Id")]
    previous: Annotated[
        Literal["seed", "pending", "approved", "rejected"], Field(title="Previous")
    ]
    state: Annotated[
        Literal["seed", "pending", "approved", "rejected"], Field(title="State")
    ]


class ReviewIn(BaseModel):
    """
    Approve or reject many examples at once (all or none: an id not in the pool is a 404).
    """

    model_config = ConfigDict(
        extra="forbid",
    )
    ids: Annotated[
        list[int], Field(description="Example ids of the pool.", title="Ids")
    ]
    state: Annotated[Literal["approved", "rejected", "pending"], Field(title="State")]
    reason: Annotated[str | None, Field(title="Reason")] = None


class ReviewOut(BaseModel):
    changed: Annotated[
        list[ReviewChangeOut],
        Field(description="Examples whose state changed.", title="Changed"),
    ]
    unchanged: Annotated[
        list[int],
        Field(
            description="Ids already in that state (or seeds, which keep theirs when asked for pending).",
            title="Unchanged",
        ),
    ]


class RoleUsageOut(BaseModel):
    role: Annotated[
        str,
        Field(
            description="The call's role, e.g. code_generation, concept_extraction; '*' for the total",
            title="Role",
        ),
    ]
    calls: Annotated[int, Field(title="Calls")]
    cache_hits: Annotated[int, Field(title="Cache Hits")]
    cache_misses: Annotated[int, Field(title="Cache Misses")]
    errors: Annotated[int, Field(title="Errors")]
    prompt_tokens: Annotated[
        int,
        Field(
            description="Tokens the endpoint processed (cache hits count 0)",
            title="Prompt Tokens",
        ),
    ]
    completion_tokens: Annotated[int, Field(title="Completion Tokens")]
    latency_ms: Annotated[
        float, Field(description="Sum of call latencies", title="Latency Ms")
    ]


class SelectionSummary(BaseModel):
    stop_reason: Annotated[str, Field(title="Stop Reason")]
    candidates: Annotated[int, Field(title="Candidates")]
    concepts: Annotated[str | None, Field(title="Concepts")]
    rough_answer: Annotated[str | None, Field(title="Rough Answer")]
    llm_errors: Annotated[list[str], Field(title="Llm Errors")]
    timings_ms: Annotated[dict[str, float], Field(title="Timings Ms")]


class StepOut(BaseModel):
    """
    One step's cost, from the LLM layer's accounting (server-counted tokens).
    """

    step: Annotated[
        Literal["features", "generation", "retry", "execution"], Field(title="Step")
    ]
    attempt: Annotated[
        int,
        Field(
            description="The try the step belongs to (0 for features).", title="Attempt"
        ),
    ]
    sample: Annotated[
        int | None,
        Field(description="The sample the step belongs to (1-based).", title="Sample"),
    ] = 1
    llm_calls: Annotated[
        int,
        Field(
            description="Calls that reached the LLM (not the cache).", title="Llm Calls"
        ),
    ]
    cached_calls: Annotated[
        int,
        Field(description="Calls answered from the LLM cache.", title="Cached Calls"),
    ]
    prompt_tokens: Annotated[int, Field(title="Prompt Tokens")]
    completion_tokens: Annotated[int, Field(title="Completion Tokens")]
    seconds: Annotated[
        float, Field(description="Wall time of the step.", title="Seconds")
    ]


class TabletopExecuteIn(BaseModel):
    """
    `POST /v1/execute` with kind "tabletop": run a robot program in the simulator, as a job.
    """

    model_config = ConfigDict(
        extra="forbid",
    )
    kind: Annotated[Literal["tabletop"], Field(title="Kind")] = "tabletop"
    code: Annotated[
        str, Field(description="The robot program (CaP-style Python)", title="Code")
    ]
    scene: Annotated[
        dict[str, Any] | None,
        Field(
            description="An explicit scene: objects and, optionally, their poses/seed",
            title="Scene",
        ),
    ] = None
    task: Annotated[
        dict[str, Any] | None,
        Field(
            description="A task {template, attributes, seed}: its scene is sampled and its success check decides `success`",
            title="Task",
        ),
    ] = None
    timeout_s: Annotated[
        float | None, Field(description="Per program", title="Timeout S")
    ] = None
    max_actions: Annotated[int | None, Field(title="Max Actions")] = None


class Totals(BaseModel):
    llm_calls: Annotated[int, Field(title="Llm Calls")]
    cached_calls: Annotated[int, Field(title="Cached Calls")]
    prompt_tokens: Annotated[int, Field(title="Prompt Tokens")]
    completion_tokens: Annotated[int, Field(title="Completion Tokens")]
    seconds: Annotated[float, Field(title="Seconds")]


class TraceStepOut(BaseModel):
    iteration: Annotated[int, Field(title="Iteration")]
    chosen: Annotated[
        int | None,
        Field(description="Example id moved into C this iteration.", title="Chosen"),
    ]
    score: Annotated[float | None, Field(title="Score")]
    pruned: Annotated[
        int | None,
        Field(description="Example id removed from C as redundant.", title="Pruned"),
    ]
    redundancy: Annotated[
        list[float] | None,
        Field(description="[R0, R1] when computed.", title="Redundancy"),
    ]
    skipped_over_budget: Annotated[list[int], Field(title="Skipped Over Budget")]
    stop: Annotated[str | None, Field(title="Stop")]


class TryOut(BaseModel):
    attempt: Annotated[
        int, Field(description="1 for the first try (of its sample).", title="Attempt")
    ]
    sample: Annotated[
        int | None,
        Field(description="The sample this try belongs to (1-based).", title="Sample"),
    ] = 1
    code: Annotated[str, Field(description="The program the LLM wrote.", title="Code")]
    prompt_added: Annotated[
        str | None,
        Field(
            description="Retries: what the follow-up added after `prompt` (each failed program, its `# Error: ...` line and a fresh start of the answer).",
            title="Prompt Added",
        ),
    ] = None
    prompt_tokens: Annotated[int, Field(title="Prompt Tokens")]
    completion_tokens: Annotated[int, Field(title="Completion Tokens")]
    cached: Annotated[
        bool,
        Field(description="The completion came from the LLM cache.", title="Cached"),
    ]
    finish_reason: Annotated[str | None, Field(title="Finish Reason")] = None
    failure: Annotated[
        str | None,
        Field(
            description="Why this try is not an answer (null: it is).", title="Failure"
        ),
    ]
    ans: Annotated[
        Any | None, Field(description="Math: `ans` as PoT normalises it.", title="Ans")
    ] = None
    stdout: Annotated[str | None, Field(title="Stdout")] = ""
    error: Annotated[
        dict[str, Any] | None,
        Field(description="The program's error: type, message, line.", title="Error"),
    ] = None
    correct: Annotated[
        bool | None, Field(description="Math, with `expected`.", title="Correct")
    ] = None
    success: Annotated[
        bool | None,
        Field(
            description="Tabletop: the task's check (null without a task).",
            title="Success",
        ),
    ] = None
    episode: Annotated[
        dict[str, Any] | None,
        Field(
            description="Tabletop: the episode (actions, final_poses, child_calls, duration_ms, ...).",
            title="Episode",
        ),
    ] = None
    renders: Annotated[list[RenderRef] | None, Field(title="Renders")] = None


class VoteGroup(BaseModel):
    ans: Annotated[
        Any, Field(description="The answer (as its first sample gave it).", title="Ans")
    ]
    samples: Annotated[
        list[int],
        Field(description="The samples that gave it (1-based).", title="Samples"),
    ]


class VoteOut(BaseModel):
    """
    PoT's self-consistency: the samples whose program ran vote with their answer.
    """

    samples: Annotated[int, Field(description="Samples drawn.", title="Samples")]
    voted: Annotated[
        int,
        Field(
            description="Samples whose last try ran to an answer (the others have no vote).",
            title="Voted",
        ),
    ]
    chosen_sample: Annotated[
        int | None,
        Field(
            description="The sample whose answer won (its first; null: no sample had an answer, the last sample is reported).",
            title="Chosen Sample",
        ),
    ]
    temperature: Annotated[float, Field(title="Temperature")]
    groups: Annotated[
        list[VoteGroup],
        Field(
            description="Answers by votes, most first; ties: first seen first.",
            title="Groups",
        ),
    ]


class Weights(BaseModel):
    """
    Weights of the four metrics; any left out keep the pool's (or the default) value.
    """

    model_config = ConfigDict(
        extra="forbid",
    )
    relevance: Annotated[float | None, Field(title="Relevance")] = None
    concept: Annotated[float | None, Field(title="Concept")] = None
    complexity: Annotated[float | None, Field(title="Complexity")] = None
    similarity: Annotated[float | None, Field(title="Similarity")] = None


class AddExamplesOut(BaseModel):
    created: Annotated[list[ExampleOut], Field(title="Created")]
    duplicates: Annotated[list[DuplicateOut], Field(title="Duplicates")]


class ChosenOut(BaseModel):
    id: Annotated[int, Field(title="Id")]
    position: Annotated[
        int, Field(description="0-based position in the prompt.", title="Position")
    ]
    question: Annotated[str, Field(title="Question")]
    answer: Annotated[str, Field(title="Answer")]
    passage: Annotated[str | None, Field(title="Passage")]
    origin: Annotated[str, Field(title="Origin")]
    score: Annotated[float, Field(description="w . m", title="Score")]
    metrics: MetricsOut


class ErrorOut(BaseModel):
    """
    The body of every 4xx (and 5xx) answer.
    """

    detail: Annotated[
        str, Field(description="What is wrong and what to do about it", title="Detail")
    ]
    field: Annotated[
        str | None,
        Field(
            description="The request field at fault (dotted path), or null",
            title="Field",
        ),
    ]
    errors: Annotated[
        list[FieldErrorOut] | None,
        Field(
            description="422 from request validation: every problem (first 50)",
            title="Errors",
        ),
    ] = None


class ExampleBatchIn(BaseModel):
    model_config = ConfigDict(
        extra="forbid",
    )
    examples: Annotated[list[ExampleIn], Field(title="Examples")]


class ImportOut(BaseModel):
    format: Annotated[str, Field(title="Format")]
    records: Annotated[int, Field(title="Records")]
    created: Annotated[
        int,
        Field(
            description="Examples stored (with dry_run: that would be stored).",
            title="Created",
        ),
    ]
    duplicates: Annotated[int, Field(title="Duplicates")]
    header_set: Annotated[bool, Field(title="Header Set")]
    rejected: Annotated[
        list[ImportRejectOut] | None,
        Field(
            description="Records whose answer failed the domain check (math: runs and sets ans; tabletop: parses; python: the pool's answer_check); not stored.",
            title="Rejected",
        ),
    ] = None
    dry_run: Annotated[bool | None, Field(title="Dry Run")] = False


class JobList(BaseModel):
    items: Annotated[list[JobSummary], Field(description="Newest first", title="Items")]
    counts: Annotated[
        dict[str, int],
        Field(description="Jobs per status, over the whole queue", title="Counts"),
    ]


class KeyList(BaseModel):
    items: Annotated[list[KeyOut], Field(title="Items")]


class LLMStatsOut(BaseModel):
    model: Annotated[str, Field(title="Model")]
    endpoint: Annotated[
        str,
        Field(
            description="The configured base URL, or 'embedded' for the built-in model",
            title="Endpoint",
        ),
    ]
    started: Annotated[
        bool,
        Field(
            description="Whether this process has started its LLM client yet",
            title="Started",
        ),
    ]
    cache: CacheOut
    total: RoleUsageOut
    roles: Annotated[list[RoleUsageOut], Field(title="Roles")]


class PoolList(BaseModel):
    items: Annotated[list[PoolOut], Field(title="Items")]


class SelectBatchIn(BaseModel):
    model_config = ConfigDict(
        extra="forbid",
    )
    max_examples: Annotated[
        int | None, Field(description="Upper bound on |C|.", title="Max Examples")
    ] = None
    exact_k: Annotated[
        int | None,
        Field(
            description="Return exactly k examples: no epsilon stop (pruning still applies).",
            title="Exact K",
        ),
    ] = None
    weights: Annotated[Weights | None, Field(description="Metric weights w.")] = None
    epsilon: Annotated[
        float | None, Field(description="Convergence threshold.", title="Epsilon")
    ] = None
    delta: Annotated[
        float | None,
        Field(description="Acceptable redundancy difference.", title="Delta"),
    ] = None
    candidates: Annotated[
        int | None,
        Field(
            description="K: size of the candidate set C' (top-K by relevance).",
            title="Candidates",
        ),
    ] = None
    token_budget: Annotated[
        int | None,
        Field(
            description="Upper bound on the rendered prompt's tokens (approximate count).",
            title="Token Budget",
        ),
    ] = None
    mmr_lambda: Annotated[
        float | None,
        Field(description="Relevance/diversity trade-off for mmr.", title="Mmr Lambda"),
    ] = None
    order: Annotated[
        Literal["best_last", "best_first", "pool"] | None,
        Field(
            description="Prompt order: best_last puts the best example right before the question; pool keeps the chosen examples in pool order, so questions that share examples share the prompt's opening (a server's prefix cache reuses it); fixed and all keep pool order.",
            title="Order",
        ),
    ] = None
    pool: Annotated[
        str, Field(description="Name of the pool to select from.", title="Pool")
    ]
    questions: Annotated[
        list[BatchQuestion],
        Field(
            description="The test questions (at most 256); each gets the selection /v1/select would give it, in this order.",
            title="Questions",
        ),
    ]
    strategy: Annotated[
        Literal["scheme1", "top_k", "mmr", "fixed", "all", "auto"] | None,
        Field(description="As in /v1/select, for every question.", title="Strategy"),
    ] = "scheme1"


class SelectIn(BaseModel):
    model_config = ConfigDict(
        extra="forbid",
    )
    max_examples: Annotated[
        int | None, Field(description="Upper bound on |C|.", title="Max Examples")
    ] = None
    exact_k: Annotated[
        int | None,
        Field(
            description="Return exactly k examples: no epsilon stop (pruning still applies).",
            title="Exact K",
        ),
    ] = None
    weights: Annotated[Weights | None, Field(description="Metric weights w.")] = None
    epsilon: Annotated[
        float | None, Field(description="Convergence threshold.", title="Epsilon")
    ] = None
    delta: Annotated[
        float | None,
        Field(description="Acceptable redundancy difference.", title="Delta"),
    ] = None
    candidates: Annotated[
        int | None,
        Field(
            description="K: size of the candidate set C' (top-K by relevance).",
            title="Candidates",
        ),
    ] = None
    token_budget: Annotated[
        int | None,
        Field(
            description="Upper bound on the rendered prompt's tokens (approximate count).",
            title="Token Budget",
        ),
    ] = None
    mmr_lambda: Annotated[
        float | None,
        Field(description="Relevance/diversity trade-off for mmr.", title="Mmr Lambda"),
    ] = None
    order: Annotated[
        Literal["best_last", "best_first", "pool"] | None,
        Field(
            description="Prompt order: best_last puts the best example right before the question; pool keeps the chosen examples in pool order, so questions that share examples share the prompt's opening (a server's prefix cache reuses it); fixed and all keep pool order.",
            title="Order",
        ),
    ] = None
    pool: Annotated[
        str, Field(description="Name of the pool to select from.", title="Pool")
    ]
    question: Annotated[str, Field(description="The test question.", title="Question")]
    passage: Annotated[
        str | None,
        Field(
            description="Context of the question (SVAMP passage, CaP `objects = [...]`).",
            title="Passage",
        ),
    ] = None
    strategy: Annotated[
        Literal["scheme1", "top_k", "mmr", "fixed", "all", "auto"] | None,
        Field(
            description="scheme1 (the paper), top_k, mmr, fixed (the pool's seed examples in pool order: PoT's fixed prompt), all (every example of the pool) or auto (the strategy and knobs the pool's accuracy calibration chose; fixed on a pool never calibrated). Default: auto on a calibrated pool, else scheme1.",
            title="Strategy",
        ),
    ] = None


class SelectKnobs(BaseModel):
    """
    The knobs of a selection, any left out keep the pool's (or the service's) value; the
    body of /v1/select adds the pool, question and strategy, /v1/solve takes them as `select`.
    """

    model_config = ConfigDict(
        extra="forbid",
    )
    max_examples: Annotated[
        int | None, Field(description="Upper bound on |C|.", title="Max Examples")
    ] = None
    exact_k: Annotated[
        int | None,
        Field(
            description="Return exactly k examples: no epsilon stop (pruning still applies).",
            title="Exact K",
        ),
    ] = None
    weights: Annotated[Weights | None, Field(description="Metric weights w.")] = None
    epsilon: Annotated[
        float | None, Field(description="Convergence threshold.", title="Epsilon")
    ] = None
    delta: Annotated[
        float | None,
        Field(description="Acceptable redundancy difference.", title="Delta"),
    ] = None
    candidates: Annotated[
        int | None,
        Field(
            description="K: size of the candidate set C' (top-K by relevance).",
            title="Candidates",
        ),
    ] = None
    token_budget: Annotated[
        int | None,
        Field(
            description="Upper bound on the rendered prompt's tokens (approximate count).",
            title="Token Budget",
        ),
    ] = None
    mmr_lambda: Annotated[
        float | None,
        Field(description="Relevance/diversity trade-off for mmr.", title="Mmr Lambda"),
    ] = None
    order: Annotated[
        Literal["best_last", "best_first", "pool"] | None,
        Field(
            description="Prompt order: best_last puts the best example right before the question; pool keeps the chosen examples in pool order, so questions that share examples share the prompt's opening (a server's prefix cache reuses it); fixed and all keep pool order.",
            title="Order",
        ),
    ] = None


class SelectOut(BaseModel):
    pool: Annotated[str, Field(title="Pool")]
    strategy: Annotated[
        str,
        Field(
            description="The strategy asked for (auto when the default was auto).",
            title="Strategy",
        ),
    ]
    strategy_used: Annotated[
        str | None,
        Field(
            description="The strategy that selected the examples (auto's calibrated choice, else the one asked for).",
            title="Strategy Used",
        ),
    ] = ""
    why: Annotated[
        str | None,
        Field(
            description="auto: why this strategy (the calibration's paired evidence, or that the pool was never calibrated).",
            title="Why",
        ),
    ] = None
    examples: Annotated[
        list[ChosenOut],
        Field(description="Chosen examples in prompt order.", title="Examples"),
    ]
    prompt: Annotated[
        str,
        Field(
            description="The few-shot prompt in the pool's format, ending with the open question.",
            title="Prompt",
        ),
    ]
    prompt_tokens: Annotated[int, Field(title="Prompt Tokens")]
    params: Annotated[
        ParamsOut,
        Field(description="The parameters in effect (defaults <- pool <- request)."),
    ]
    trace: Annotated[list[TraceStepOut], Field(title="Trace")]
    stop_reason: Annotated[str, Field(title="Stop Reason")]
    candidates: Annotated[int, Field(title="Candidates")]
    llm_calls: Annotated[
        int,
        Field(
            description="LLM calls this request made (0 when the features were cached).",
            title="Llm Calls",
        ),
    ]
    concepts: Annotated[
        str | None,
        Field(description="The question's LLM concept list.", title="Concepts"),
    ]
    rough_answer: Annotated[
        str | None,
        Field(description="The LLM's zero-shot rough answer.", title="Rough Answer"),
    ]
    llm_errors: Annotated[list[str], Field(title="Llm Errors")]
    timings_ms: Annotated[dict[str, float], Field(title="Timings Ms")]
    feature_cached_calls: Annotated[
        int | None,
        Field(
            description="Feature calls the LLM cache answered (0 when this process had the question's features already).",
            title="Feature Cached Calls",
        ),
    ] = 0
    feature_prompt_tokens: Annotated[
        int | None,
        Field(
            description="Prompt tokens of the feature calls.",
            title="Feature Prompt Tokens",
        ),
    ] = 0
    feature_completion_tokens: Annotated[
        int | None,
        Field(
            description="Completion tokens of the feature calls.",
            title="Feature Completion Tokens",
        ),
    ] = 0
    domain: Annotated[
        str | None, Field(description="The pool's domain.", title="Domain")
    ] = "math"
    prompt_format: Annotated[
        str | None,
        Field(description="The pool's prompt format.", title="Prompt Format"),
    ] = "pot"


class SolveIn(BaseModel):
    """
    One question to a checked answer: select, prompt, generate, run, retry on failure.
    """

    model_config = ConfigDict(
        extra="forbid",
    )
    pool: Annotated[
        str,
        Field(
            description="Name of the pool whose examples prompt the LLM.", title="Pool"
        ),
    ]
    question: Annotated[
        str | None,
        Field(
            description="The question (math), or the instruction for a tabletop scene (a whole CaP query `objects = [...]\\n# ...` is taken as it is). With a task, leave it out: the task's query is used.",
            title="Question",
        ),
    ] = None
    passage: Annotated[
        str | None,
        Field(description="Context of the question (SVAMP).", title="Passage"),
    ] = None
    task: Annotated[
        dict[str, Any] | None,
        Field(
            description="Tabletop: a task {template, attributes?, seed?}; its scene is sampled, its query `objects = [...]\\n# <instruction>.` is the question and its check decides success.",
            title="Task",
        ),
    ] = None
    scene: Annotated[
        dict[str, Any] | None,
        Field(
            description='Tabletop: an explicit scene {"objects": [...], "seed"?} (no check).',
            title="Scene",
        ),
    ] = None
    strategy: Annotated[
        Literal["scheme1", "top_k", "mmr", "fixed", "all", "auto"] | None,
        Field(
            description="scheme1 (the paper), top_k, mmr, fixed (the pool's seed examples in pool order: PoT's fixed prompt), all (every example of the pool) or auto (the strategy and knobs the pool's accuracy calibration chose; fixed on a pool never calibrated). Default: auto on a calibrated pool, else scheme1.",
            title="Strategy",
        ),
    ] = None
    select: Annotated[
        SelectKnobs | None,
        Field(description="The /v1/select knobs (weights, epsilon, ...)."),
    ] = None
    retries: Annotated[
        int | None,
        Field(
            description="Tries after the first: a program that crashes, times out, sets no `ans` or (with a task) fails its check goes back to the LLM with its error.",
            title="Retries",
        ),
    ] = 0
    samples: Annotated[
        int | None,
        Field(
            description="Self-consistency (PoT): programs sampled at `temperature`, each with its own `retries`; the answer is the majority over the samples whose program ran (ties: the answer that came first). 1: one greedy program.",
            title="Samples",
        ),
    ] = 1
    temperature: Annotated[
        float | None,
        Field(
            description="Sampling temperature; default 0 for one sample, 0.4 (PoT's) for several.",
            title="Temperature",
        ),
    ] = None
    seed: Annotated[
        int | None,
        Field(
            description="Samples: sample i is drawn with seed + i (and cached under it), so the same request gives the same samples; change it for fresh ones.",
            title="Seed",
        ),
    ] = 0
    max_tokens: Annotated[
        int | None,
        Field(
            description="Completion limit per try (default: the pool format's).",
            title="Max Tokens",
        ),
    ] = None
    expected: Annotated[
        float | bool | str | list[Any] | dict[str, Any] | None,
        Field(
            description="Math: the gold answer; the response then has `correct` (never retried on). Python pools: the expected `ans`, any JSON value (compared as a whole).",
            title="Expected",
        ),
    ] = None
    use_abs: Annotated[
        bool | None,
        Field(
            description="Math: compare abs(ans), as PoT does for SVAMP.",
            title="Use Abs",
        ),
    ] = False
    timeout_s: Annotated[
        float | None,
        Field(
            description="Per program run (default: the sandbox's / the tabletop's).",
            title="Timeout S",
        ),
    ] = None


class SolveOut(BaseModel):
    pool: Annotated[str, Field(title="Pool")]
    domain: Annotated[str, Field(title="Domain")]
    strategy: Annotated[
        str,
        Field(
            description="The strategy asked for (auto when the default was auto).",
            title="Strategy",
        ),
    ]
    strategy_used: Annotated[
        str | None,
        Field(
            description="The strategy that selected the examples.",
            title="Strategy Used",
        ),
    ] = ""
    why: Annotated[
        str | None, Field(description="auto: why this strategy.", title="Why")
    ] = None
    model: Annotated[
        str, Field(description="The LLM that wrote the code.", title="Model")
    ]
    question: Annotated[
        str,
        Field(
            description="The question as the prompt ends with it (tabletop: the CaP query).",
            title="Question",
        ),
    ]
    passage: Annotated[str | None, Field(title="Passage")] = None
    ok: Annotated[
        bool,
        Field(
            description="The last try's program ran to an answer (math) or without error and, with a task, passed its check.",
            title="Ok",
        ),
    ]
    ans: Annotated[
        Any | None, Field(description="Math: the last try's `ans`.", title="Ans")
    ] = None
    correct: Annotated[
        bool | None,
        Field(
            description="Math, with `expected`: the last try's answer is right.",
            title="Correct",
        ),
    ] = None
    success: Annotated[
        bool | None,
        Field(
            description="Tabletop: the last try's verdict (null without a task).",
            title="Success",
        ),
    ] = None
    error: Annotated[
        dict[str, Any] | None, Field(description="The last try's error.", title="Error")
    ] = None
    code: Annotated[str, Field(description="The last try's program.", title="Code")]
    renders: Annotated[
        list[RenderRef] | None,
        Field(description="Tabletop: the last try's images.", title="Renders"),
    ] = None
    tries: Annotated[list[TryOut], Field(title="Tries")]
    examples: Annotated[
        list[ExampleUsed],
        Field(
            description="The examples in the prompt, in prompt order.", title="Examples"
        ),
    ]
    prompt: Annotated[
        str, Field(description="The few-shot prompt of the first try.", title="Prompt")
    ]
    prompt_tokens: Annotated[
        int,
        Field(
            description="The first try's prompt as the LLM counted it.",
            title="Prompt Tokens",
        ),
    ]
    selection: SelectionSummary
    steps: Annotated[
        list[StepOut],
        Field(
            description="features, then per try generation (or retry) and execution.",
            title="Steps",
        ),
    ]
    totals: Totals
    vote: Annotated[
        VoteOut | None,
        Field(
            description="With samples > 1: the vote; the top-level answer fields are then the winning sample's last try."
        ),
    ] = None
    job_id: Annotated[
        str | None,
        Field(description="Set when the solve ran as a job.", title="Job Id"),
    ] = None


class SelectBatchOut(BaseModel):
    pool: Annotated[str, Field(title="Pool")]
    strategy: Annotated[str, Field(title="Strategy")]
    results: Annotated[
        list[SelectOut],
        Field(description="One per question, in the request's order.", title="Results"),
    ]
    embedding_calls: Annotated[
        int,
        Field(
            description="Encoder calls this request made: 1, or 0 when every question's features were cached.",
            title="Embedding Calls",
        ),
    ]
    llm_calls: Annotated[
        int,
        Field(
            description="LLM calls for the questions' features, all questions.",
            title="Llm Calls",
        ),
    ]
    timings_ms: Annotated[
        dict[str, float],
        Field(
            description="features (LLM texts and the one encoder call), select (every question's selection), total",
            title="Timings Ms",
        ),
    ]
