"""Path and query parameters shared by the routers, with the bounds openapi.yaml documents."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Depends, Path, Query

from app.api.deps import SettingsDep
from app.errors import InvalidInput
from app.examples.schemas import POOL_NAME_PATTERN
from app.schema_types import INT32_MAX

PoolName = Annotated[str, Path(pattern=POOL_NAME_PATTERN, description="The pool's name")]
# Ids are 32-bit INTEGER columns (on PostgreSQL): a larger one is a 422, never a driver error.
ExampleId = Annotated[int, Path(ge=1, le=INT32_MAX, description="The example's id")]

WAIT_PARAM = "wait_s"


def _check_wait(wait_s: float, limit: float) -> float:
    if wait_s > limit:
        raise InvalidInput(f"wait_s: at most {limit:g} s on this server "
                           "(EXEMPLAR_JOB_WAIT_TIMEOUT_S)", field=WAIT_PARAM)
    return wait_s


def _wait_for_submit(
    settings: SettingsDep,
    wait_s: Annotated[float | None, Query(ge=0, description="With wait=true: the longest wait in "
                                          "seconds, at most EXEMPLAR_JOB_WAIT_TIMEOUT_S (the "
                                          "schema's maximum; default: that setting)")] = None,
) -> float:
    limit = settings.jobs.wait_timeout_s
    return limit if wait_s is None else _check_wait(wait_s, limit)


def _wait_for_poll(
    settings: SettingsDep,
    wait_s: Annotated[float, Query(ge=0, description="Wait up to this long for the job to finish, "
                                   "at most EXEMPLAR_JOB_WAIT_TIMEOUT_S (the schema's maximum)")] = 0.0,
) -> float:
    return _check_wait(wait_s, settings.jobs.wait_timeout_s)


# The longest wait of a request, checked against the server's `jobs.wait_timeout_s` (the
# `maximum` that `bound_wait_params` writes into the served schema): with ?wait=true on
# /v1/execute and /v1/solve (default: the setting), and on GET /v1/jobs/{id} (default: 0).
WaitS = Annotated[float, Depends(_wait_for_submit)]
PollWaitS = Annotated[float, Depends(_wait_for_poll)]


def bound_wait_params(spec: dict[str, Any], max_s: float) -> None:
    """Write the server's longest wait as the `maximum` of every `wait_s` query parameter."""
    for path_item in spec.get("paths", {}).values():
        for op in path_item.values():
            if not isinstance(op, dict):
                continue
            for param in op.get("parameters", []):
                if param.get("name") != WAIT_PARAM or param.get("in") != "query":
                    continue
                schema = param["schema"]
                for branch in schema.get("anyOf", [schema]):
                    if branch.get("type") == "number":
                        branch["maximum"] = max_s
