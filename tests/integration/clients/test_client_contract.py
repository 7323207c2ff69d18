"""exemplar_client held to openapi.yaml: a method for every operation (sync and async), a
model for every schema with the schema's fields, and each model field required exactly when
the schema requires it. A route or schema added, renamed or changed without the client fails
here (regenerate the models: clients/python/scripts/generate_models.py)."""

from __future__ import annotations

import inspect

import yaml

from tests.integration.clients.helpers import OPENAPI, import_client_from_source

import_client_from_source()

from exemplar_client import AsyncExemplarClient, ExemplarClient, models  # noqa: E402

SPEC = yaml.safe_load(OPENAPI.read_text())


def operations() -> dict[str, tuple[str, str]]:
    return {op["operationId"]: (method, path) for path, item in SPEC["paths"].items()
            for method, op in item.items()}


def test_every_operation_id_reads_as_a_name_and_is_unique():
    ids = [op["operationId"] for item in SPEC["paths"].values() for op in item.values()]
    assert len(ids) == len(set(ids))
    for op_id in ids:
        assert op_id.isidentifier() and op_id == op_id.lower() and "_v1_" not in op_id, op_id


def test_every_operation_has_a_sync_and_an_async_method():
    for op_id, where in operations().items():
        sync = getattr(ExemplarClient, op_id, None)
        assert callable(sync), f"ExemplarClient has no {op_id} for {where}"
        assert not inspect.iscoroutinefunction(sync)
        async_ = getattr(AsyncExemplarClient, op_id, None)
        assert async_ is not None and inspect.iscoroutinefunction(async_), \
            f"AsyncExemplarClient has no coroutine {op_id} for {where}"


def test_every_path_parameter_is_a_method_parameter():
    for op_id, (method, path) in operations().items():
        op = SPEC["paths"][path][method]
        params = inspect.signature(getattr(ExemplarClient, op_id)).parameters
        for p in op.get("parameters", []):
            if p["in"] == "path":
                assert p["name"] in params, f"{op_id}: no parameter {p['name']}"
            elif p["in"] == "query":
                assert p["name"] in params, f"{op_id}: no keyword for query parameter {p['name']}"


def test_every_schema_is_a_model_with_its_fields():
    for name, schema in SPEC["components"]["schemas"].items():
        model = getattr(models, name, None)
        assert model is not None, f"exemplar_client.models has no {name}"
        fields = {(f.alias or key): f for key, f in model.model_fields.items()}
        assert set(fields) == set(schema.get("properties", {})), name
        required = set(schema.get("required", []))
        assert {k for k, f in fields.items() if f.is_required()} == required, name
        forbids = schema.get("additionalProperties") is False
        assert (model.model_config.get("extra") == "forbid") == forbids, name
