"""Path and query parameters shared by the routers, with the bounds openapi.yaml documents."""

from __future__ import annotations

from typing import Annotated

from fastapi import Path, Query

from app.examples.schemas import POOL_NAME_PATTERN
from app.schema_types import INT32_MAX

PoolName = Annotated[str, Path(pattern=POOL_NAME_PATTERN, description="The pool's name")]
# Ids are 32-bit INTEGER columns (on PostgreSQL): a larger one is a 422, never a driver error.
ExampleId = Annotated[int, Path(ge=1, le=INT32_MAX, description="The example's id")]
# A job-backed request's longest wait with `?wait=true` (/v1/execute tabletop, /v1/solve).
WaitS = Annotated[float | None, Query(gt=0, description="longest wait (capped by "
                                      "EXEMPLAR_JOB_WAIT_TIMEOUT_S)")]
