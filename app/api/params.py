"""Path parameters shared by the routers, with the bounds openapi.yaml documents."""

from __future__ import annotations

from typing import Annotated

from fastapi import Path

from app.examples.schemas import POOL_NAME_PATTERN
from app.schema_types import INT64_MAX

PoolName = Annotated[str, Path(pattern=POOL_NAME_PATTERN, description="The pool's name")]
# Bounded to what the database can look up: a larger id is a 422, never an OverflowError.
ExampleId = Annotated[int, Path(ge=1, le=INT64_MAX, description="The example's id")]
