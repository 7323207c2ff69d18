"""What /v1/jobs returns."""

from __future__ import annotations

from enum import StrEnum
from typing import Annotated, Any

from pydantic import BaseModel, Field, GetCoreSchemaHandler
from pydantic_core import CoreSchema, core_schema

from app.jobs.states import AttemptOutcome, JobState
from app.schema_types import UTCDateTime


class _Values:
    """A field of a StrEnum validated as the literal of its values, then made the member: the
    same errors as a ``Literal`` of them and the same schema (the values in place, as
    openapi.yaml has always had them). The field is annotated ``str`` (a member is one):
    FastAPI adds every Enum class it finds in an annotation to openapi.yaml as a component."""

    def __init__(self, states: type[StrEnum]) -> None:
        self.states = states

    def __get_pydantic_core_schema__(self, _source: Any, _handler: GetCoreSchemaHandler) -> CoreSchema:
        return core_schema.no_info_after_validator_function(
            self.states, core_schema.literal_schema([s.value for s in self.states]))


JobStatus = Annotated[str, _Values(JobState)]  # a JobState


class JobImageRef(BaseModel):
    name: str
    url: str = Field(description="GET it for the PNG")


class JobAttemptOut(BaseModel):
    """One attempt at the job: retry (a retryable failure, queued again), released (handed back
    at a worker's shutdown, not counted), lease_expired (its worker stopped heartbeating)."""

    attempt: int
    worker_id: str | None = None
    outcome: Annotated[str, _Values(AttemptOutcome)]  # an AttemptOutcome
    error: dict[str, Any] | None = None
    started_at: UTCDateTime | None = None
    finished_at: UTCDateTime | None = None


class JobOut(BaseModel):
    id: str
    kind: str
    status: JobStatus
    progress: dict[str, Any] = Field(default_factory=dict)
    result: dict[str, Any] | None = Field(
        default=None, description="The handler's result; for tabletop: success, error, actions, "
        "final_poses, … (see docs of app.tabletop.jobs)"
    )
    error: dict[str, Any] | None = Field(
        default=None, description="Why the job failed: type, message (and traceback)"
    )
    attempts: int
    max_attempts: int
    cancel_requested: bool
    images: list[JobImageRef] = Field(default_factory=list)
    created_at: UTCDateTime | None = None
    started_at: UTCDateTime | None = None
    finished_at: UTCDateTime | None = None
    not_before: UTCDateTime | None = Field(
        default=None, description="Queued after a retryable failure: not run before this time "
        "(EXEMPLAR_JOB_RETRY_BACKOFF_S)")
    history: list[JobAttemptOut] = Field(
        default_factory=list, description="Every attempt so far, oldest first (a retried job "
        "keeps the attempts before its retry)")


def job_out(job: dict[str, Any]) -> JobOut:
    """A `JobQueue.get` row as the API shows it."""
    return JobOut(
        id=job["id"],
        kind=job["kind"],
        status=job["status"],
        progress=job.get("progress") or {},
        result=job.get("result"),
        error=job.get("error"),
        attempts=job["attempts"],
        max_attempts=job["max_attempts"],
        cancel_requested=bool(job["cancel_requested"]),
        images=[
            JobImageRef(name=name, url=f"/v1/jobs/{job['id']}/images/{name}")
            for name in job.get("images", [])
        ],
        created_at=job.get("created_at"),
        started_at=job.get("started_at"),
        finished_at=job.get("finished_at"),
        not_before=job.get("not_before"),
        history=[JobAttemptOut(**a) for a in job.get("history", [])],
    )


class JobSummary(BaseModel):
    """A job in a listing: its state, without payload, result or images (GET the job for them)."""

    id: str
    kind: str
    status: JobStatus
    progress: dict[str, Any] = Field(default_factory=dict)
    attempts: int
    max_attempts: int
    cancel_requested: bool
    created_at: UTCDateTime | None = None
    started_at: UTCDateTime | None = None
    finished_at: UTCDateTime | None = None


class JobList(BaseModel):
    items: list[JobSummary] = Field(description="Newest first")
    counts: dict[str, int] = Field(description="Jobs per status, over the whole queue")
