"""The API contract as a client meets it (uvicorn on loopback, SQLite and PostgreSQL): one error
body for every 4xx, the body-size limit with and without Content-Length, strict types where a
coercion would change the meaning, database-range integers, and UTC timestamps."""

from __future__ import annotations

import re
from datetime import UTC, datetime

import httpx
import pytest

from tests.integration.api.serving import serve

LIMIT_BYTES = 4096
RFC3339_UTC = re.compile(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d(\.\d+)?(Z|\+00:00)$")


@pytest.fixture(scope="module")
def api(db_url):
    with serve(db_url, env={"EXEMPLAR_MAX_IMPORT_BYTES": str(LIMIT_BYTES),
                            "EXEMPLAR_MAX_BODY_BYTES": str(LIMIT_BYTES)}) as server:
        with httpx.Client(base_url=server.base_url, timeout=30) as client:
            yield client


@pytest.fixture(scope="module")
def pool(api):
    name = "contract"
    assert api.post("/v1/pools", json={"name": name, "domain": "math"}).status_code == 201
    r = api.post(f"/v1/pools/{name}/examples",
                 json={"examples": [{"question": "Tom has 3 apples and buys 2.", "answer": "ans = 5"}]})
    assert r.status_code == 201, r.text
    return name, r.json()["created"][0]


def assert_error(response: httpx.Response, status: int, field: str | None = None) -> dict:
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith("application/json")
    body = response.json()
    assert isinstance(body["detail"], str) and body["detail"]
    assert "field" in body and body["field"] == field
    return body


def test_every_error_has_detail_and_field(api, pool):
    name, _ = pool
    assert_error(api.get("/v1/pools/nope"), 404, "name")
    assert_error(api.post("/v1/pools", json={"name": name, "domain": "math"}), 409, "name")
    body = assert_error(api.post("/v1/pools", json={"name": "x", "domain": "poetry"}), 422, "domain")
    assert body["errors"][0]["field"] == "domain"
    assert_error(api.get(f"/v1/pools/{name}/examples", params={"limit": 0}), 422, "limit")
    assert_error(api.post("/v1/select", content=b"{not json", headers={"content-type": "application/json"}),
                 400)
    assert_error(api.get("/v1/jobs/no-such-job"), 404, "job_id")


def test_a_body_over_the_limit_is_413_with_or_without_content_length(api, pool):
    name, _ = pool
    big = b"x" * (LIMIT_BYTES + 1)
    body = assert_error(api.post(f"/v1/pools/{name}/import", content=big), 413)
    assert "EXEMPLAR_MAX_IMPORT_BYTES" in body["detail"]

    def chunks():  # no Content-Length: httpx sends it chunked
        for _ in range(8):
            yield b"y" * 1024

    r = api.post(f"/v1/pools/{name}/import", content=chunks())
    assert r.request.headers.get("transfer-encoding") == "chunked"
    assert "EXEMPLAR_MAX_IMPORT_BYTES" in assert_error(r, 413)["detail"]
    r = api.post("/v1/execute", content=chunks(), headers={"content-type": "application/json"})
    assert "EXEMPLAR_MAX_BODY_BYTES" in assert_error(r, 413)["detail"]
    # Under the limit, chunked, the body goes through whole.
    small = api.post("/v1/execute", content=iter([b'{"code": "ans = ', b'12 * 5"}']),
                     headers={"content-type": "application/json"})
    assert small.status_code == 200 and small.json()["ans"] == 60


@pytest.mark.parametrize("body, field", [
    ({"kind": "python", "code": "ans = 1", "use_abs": 0}, "use_abs"),
    ({"kind": "python", "code": "ans = 1", "timeout_s": True}, "timeout_s"),
    ({"kind": "python", "code": "ans = 1", "rel_tol": False}, "rel_tol"),
])
def test_execute_refuses_a_number_for_a_boolean_and_back(api, body, field):
    assert_error(api.post("/v1/execute", json=body), 422, field)


def test_examples_refuse_booleans_and_out_of_range_integers(api, pool):
    name, _ = pool
    one = {"question": "q?", "answer": "ans = 1"}
    for extra, field in [({"stage": True}, "examples.0.stage"),
                         ({"iteration": False}, "examples.0.iteration"),
                         ({"parent_id": 2**70}, "examples.0.parent_id"),
                         ({"parent_id": 2**40}, "examples.0.parent_id"),
                         ({"iteration": 2**40}, "examples.0.iteration"),
                         ({"question": "nul\x00here"}, "examples.0.question")]:
        r = api.post(f"/v1/pools/{name}/examples", json={"examples": [{**one, **extra}]})
        assert_error(r, 422, field)
    for strategy_field in ("max_examples", "candidates"):
        r = api.post("/v1/select", json={"pool": name, "question": "q?", strategy_field: True})
        assert_error(r, 422, strategy_field)
    r = api.post("/v1/augment", json={"pool": name, "stages": [True]})
    assert_error(r, 422, "stages")


@pytest.mark.parametrize("example_id", [2**31, 2**63, 2**70, 0, -1])
def test_an_example_id_out_of_range_is_422_not_500(api, pool, example_id):
    name, _ = pool
    assert_error(api.get(f"/v1/pools/{name}/examples/{example_id}"), 422, "example_id")
    assert_error(api.delete(f"/v1/pools/{name}/examples/{example_id}"), 422, "example_id")


def test_timestamps_are_rfc3339_utc(api, pool):
    name, example = pool
    stamps = [example["created_at"], api.get(f"/v1/pools/{name}").json()["created_at"],
              api.get(f"/v1/pools/{name}/examples/{example['id']}").json()["created_at"]]
    job = api.post("/v1/execute", json={"kind": "tabletop", "code": "pass",
                                        "scene": {"objects": ["red block"]}})
    assert job.status_code == 202, job.text
    stamps.append(job.json()["created_at"])
    stamps.append(api.get(f"/v1/jobs/{job.json()['id']}").json()["created_at"])
    for stamp in stamps:
        assert RFC3339_UTC.match(stamp), stamp
        parsed = datetime.fromisoformat(stamp)
        assert parsed.utcoffset() == UTC.utcoffset(None)
        assert abs((datetime.now(UTC) - parsed).total_seconds()) < 600
