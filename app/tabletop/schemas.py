"""What the tabletop branch of /v1/execute accepts; the `tabletop` job's payload is the same model."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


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
