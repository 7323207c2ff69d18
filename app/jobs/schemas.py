"""What /v1/jobs and the tabletop branch of /v1/execute accept and return."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from app.schema_types import UTCDateTime

JobStatus = Literal["queued", "running", "succeeded", "failed", "cancelled"]


class JobImageRef(BaseModel):
    name: str
    url: str = Field(description="GET it for the PNG")


class JobOut(BaseModel):
    id: str
    kind: str
    status: JobStatus
    progress: dict[str, Any] = Field(default_factory=dict)
    result: dict[str, Any] | None = Field(
        default=None, description="The handler's result; for tabletop: success, error, actions, "
        "final_poses, … (see docs of app.jobs.handlers.tabletop)"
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
    )


class TabletopExecuteIn(BaseModel):
    """`POST /v1/execute` with kind "tabletop": run a robot program in the simulator, as a job."""

    model_config = ConfigDict(extra="forbid")

    kind: Literal["tabletop"] = "tabletop"
    code: str = Field(min_length=1, description="The robot program (CaP-style Python)")
    scene: dict[str, Any] | None = Field(
        default=None, description="An explicit scene: objects and, optionally, their poses/seed"
    )
    task: dict[str, Any] | None = Field(
        default=None, description="A task {template, attributes, seed}: its scene is sampled "
        "and its success check decides `success`"
    )
    timeout_s: float | None = Field(default=None, gt=0, le=600, strict=True, description="Per program")
    max_actions: int | None = Field(default=None, ge=1, le=10_000, strict=True)

    @model_validator(mode="after")
    def _one_scene_source(self) -> TabletopExecuteIn:
        if self.scene is not None and self.task is not None:
            raise ValueError("give either `scene` or `task`, not both (a task samples its own scene)")
        return self
