"""Query parameters as openapi.yaml bounds them: `wait_s` at most the server's wait (the
schema's maximum is the running server's setting), enum filters validated, operation ids that
read as names."""

from __future__ import annotations

import pytest

WAIT_LIMIT_S = 7.5


@pytest.fixture(autouse=True)
def _wait_limit(monkeypatch):
    monkeypatch.setenv("EXEMPLAR_JOB_WAIT_TIMEOUT_S", str(WAIT_LIMIT_S))


TABLETOP = {"kind": "tabletop", "code": "say('hi')", "scene": {"objects": ["red block"]}}


def test_wait_s_above_the_servers_wait_is_a_422(client):
    for method, path, body in (("post", "/v1/execute", TABLETOP),
                               ("post", "/v1/solve", {"pool": "p", "question": "q?"}),
                               ("get", "/v1/jobs/nope", None)):
        for value in (6.9e16, WAIT_LIMIT_S + 0.5, -1):
            kwargs = {"json": body} if body else {}
            r = getattr(client, method)(path, params={"wait": "true", "wait_s": value}, **kwargs)
            assert r.status_code == 422, (path, value, r.text)
            assert r.json()["field"] == "wait_s", r.json()
    # the limit itself is taken
    assert client.get("/v1/jobs/nope", params={"wait_s": WAIT_LIMIT_S}).status_code == 404


def test_the_served_schema_states_the_servers_wait(client):
    spec = client.get("/openapi.json").json()
    found = 0
    for path, item in spec["paths"].items():
        for op in item.values():
            for param in op.get("parameters", []):
                if param["name"] == "wait_s":
                    schema = param["schema"]
                    numbers = [b for b in schema.get("anyOf", [schema]) if b.get("type") == "number"]
                    assert [b["maximum"] for b in numbers] == [WAIT_LIMIT_S], path
                    found += 1
    assert found == 3


def test_every_numeric_query_parameter_is_bounded(client):
    spec = client.get("/openapi.json").json()
    for path, item in spec["paths"].items():
        for op in item.values():
            for param in op.get("parameters", []):
                schema = param["schema"]
                for branch in schema.get("anyOf", [schema]):
                    if branch.get("type") in ("number", "integer"):
                        assert "maximum" in branch and "minimum" in branch, (path, param["name"])


def test_enum_filters_refuse_unknown_values(client):
    assert client.post("/v1/pools", json={"name": "p", "domain": "math"}).status_code == 201
    for path, params in (("/v1/jobs", {"kind": "other"}), ("/v1/jobs", {"status": "done"}),
                         ("/v1/pools/p/examples", {"origin": "made-up"})):
        r = client.get(path, params=params)
        assert r.status_code == 422 and r.json()["field"] == next(iter(params)), r.text
    r = client.post("/v1/pools/p/import", params={"format": "xml"}, content=b"{}")
    assert r.status_code == 422 and r.json()["field"] == "format"
    assert client.get("/v1/jobs", params={"kind": "solve"}).status_code == 200


def test_operation_ids_are_the_routes_names(client):
    spec = client.get("/openapi.json").json()
    ids = {(path, method): op["operationId"] for path, item in spec["paths"].items()
           for method, op in item.items()}
    assert len(set(ids.values())) == len(ids)
    assert ids[("/v1/pools", "post")] == "create_pool"
    assert ids[("/v1/select", "post")] == "select_examples"
    assert ids[("/v1/pools/{name}/examples", "post")] == "add_examples"
    assert ids[("/v1/keys", "post")] == "create_key"
