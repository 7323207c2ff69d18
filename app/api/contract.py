"""The parts of openapi.yaml no single route declares: the ErrorOut body of every error status,
and the statuses that come from the request layer rather than from a route.

Routes declare what they can answer themselves (``responses=error_responses(404, 409)``);
this adds the server's longest wait as the maximum of every `wait_s`, and, for every operation, the 422 of request validation (with ErrorOut in place of
FastAPI's HTTPValidationError, which this service never sends), and for every operation with a
body the 413 of the body-size limit and, for a JSON body, the 400 of a body that is not JSON.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI

from app.api.errors import ERROR_DESCRIPTIONS, ErrorOut
from app.api.params import bound_wait_params

_REF = "#/components/schemas/ErrorOut"
_METHODS = {"get", "put", "post", "delete", "patch", "head", "options"}


def _error(code: int) -> dict[str, Any]:
    return {"description": ERROR_DESCRIPTIONS[code],
            "content": {"application/json": {"schema": {"$ref": _REF}}}}


def apply_contract(spec: dict[str, Any]) -> dict[str, Any]:
    """Rewrite an OpenAPI document from FastAPI in place (and return it)."""
    schemas = spec.setdefault("components", {}).setdefault("schemas", {})
    schemas.pop("HTTPValidationError", None)
    schemas.pop("ValidationError", None)
    error_schema = ErrorOut.model_json_schema(ref_template="#/components/schemas/{model}")
    for name, sub in error_schema.pop("$defs", {}).items():
        schemas.setdefault(name, sub)
    schemas.setdefault("ErrorOut", error_schema)

    for path_item in spec.get("paths", {}).values():
        for method, op in path_item.items():
            if method not in _METHODS:
                continue
            responses = op.setdefault("responses", {})
            if "422" in responses or op.get("parameters") or op.get("requestBody"):
                description = responses.get("422", {}).get("description")
                if description in (None, "Validation Error"):
                    description = ERROR_DESCRIPTIONS[422]
                responses["422"] = {**_error(422), "description": description}
            body = op.get("requestBody")
            if body:
                responses.setdefault("413", _error(413))
                if "application/json" in body.get("content", {}):
                    responses.setdefault("400", _error(400))
            op["responses"] = dict(sorted(responses.items()))
    return spec


def install_contract(app: FastAPI) -> None:
    generate = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            spec = apply_contract(generate())
            bound_wait_params(spec, app.state.services.settings.jobs.wait_timeout_s)
            app.openapi_schema = spec
        return app.openapi_schema

    app.openapi = openapi  # type: ignore[method-assign]
