"""Stored poison: nothing a client sends is committed unless it can be read back and exported as
JSON. Deep or large metadata, NaN/Infinity and lone surrogates are a 422 on SQLite and on
PostgreSQL (uvicorn on loopback: the `live_url` fixture), never a 500 and never a row that
breaks `GET /v1/pools/P/examples` for everyone."""

from __future__ import annotations

import json

import httpx
import pytest
from pydantic import BaseModel, field_serializer
from sqlalchemy import func, select

from app.api.deps import commit_answer
from app.store.models import Pool
from tests.integration.api.security.attack import error, raw_json, strict_json


@pytest.fixture
def api(live_url):
    with httpx.Client(base_url=live_url, timeout=60) as client:
        assert client.post("/v1/pools", json={"name": "P", "domain": "math"}).status_code == 201
        yield client


def _nested(depth: int) -> dict:
    value: dict = {"leaf": 1}
    for _ in range(depth - 1):
        value = {"d": value}
    return value


def _example(**fields) -> dict:
    return {"question": "Tom has 3 apples and buys 2 more.", "answer": "ans = 3 + 2", **fields}


def _assert_pool_intact(api: httpx.Client, count: int = 0) -> None:
    listing = api.get("/v1/pools/P/examples")
    assert listing.status_code == 200, listing.text[:300]
    assert len(listing.json()["items"]) == count
    export = api.get("/v1/pools/P/export")
    assert export.status_code == 200
    for line in export.text.splitlines():
        strict_json(line)


@pytest.mark.parametrize("metadata, status, needle", [
    (_nested(256), 413, "EXEMPLAR_MAX_JSON_DEPTH"),   # the report's attack: refused unparsed
    (_nested(20), 422, "EXEMPLAR_MAX_METADATA_DEPTH"),
    ({"blob": "x" * 20_000}, 422, "EXEMPLAR_MAX_METADATA_BYTES"),
    ({f"k{i}": i for i in range(3000)}, 422, "EXEMPLAR_MAX_METADATA_BYTES"),
])
def test_deep_or_large_metadata_is_refused_and_nothing_is_stored(api, metadata, status, needle):
    r = api.post("/v1/pools/P/examples", json={"examples": [_example(metadata=metadata)]})
    assert needle in error(r, status)
    _assert_pool_intact(api)


def test_deep_expected_output_and_selection_params_are_refused(api):
    r = api.post("/v1/pools/P/examples",
                 json={"examples": [_example(expected_output=[[[[[[[[[[1]]]]]]]]]])]})
    assert "expected_output" in error(r, 422)
    r = api.post("/v1/pools", json={"name": "Q", "domain": "math",
                                    "selection_params": _nested(12)})
    assert "selection_params" in error(r, 422)
    assert api.get("/v1/pools/Q").status_code == 404
    _assert_pool_intact(api)


@pytest.mark.parametrize("number", [b"NaN", b"Infinity", b"-Infinity", b"1e999", b"-1e400"])
def test_non_finite_numbers_are_422_on_both_databases(api, number):
    for body in (b'{"examples": [{"question": "q", "answer": "ans = 1", "metadata": {"x": %s}}]}',
                 b'{"examples": [{"question": "q", "answer": "ans = 1", "expected_output": %s}]}',
                 b'{"name": "Q", "domain": "math", "selection_params": {"w": [1, %s]}}'):
        path = "/v1/pools" if b"selection_params" in body else "/v1/pools/P/examples"
        assert error(raw_json(api, "POST", path, body % number), 422)
    _assert_pool_intact(api)


SURROGATE = b"x\\ud800y"  # JSON's escape of a lone high surrogate


@pytest.mark.parametrize("path, template", [
    ("/v1/pools", b'{"name": "Q", "domain": "math", "description": "%s"}'),
    ("/v1/pools", b'{"name": "Q", "domain": "math", "prompt_header": "%s"}'),
    ("/v1/pools/P/examples", b'{"examples": [{"question": "%s", "answer": "ans = 1"}]}'),
    ("/v1/pools/P/examples", b'{"examples": [{"question": "q", "answer": "ans = %s"}]}'),
    ("/v1/pools/P/examples",
     b'{"examples": [{"question": "q", "answer": "ans = 1", "passage": "%s"}]}'),
    ("/v1/pools/P/examples",
     b'{"examples": [{"question": "q", "answer": "ans = 1", "metadata": {"%s": 1}}]}'),
    ("/v1/pools/P/examples",
     b'{"examples": [{"question": "q", "answer": "ans = 1", "metadata": {"k": ["%s"]}}]}'),
    ("/v1/select", b'{"pool": "P", "question": "%s"}'),
    ("/v1/execute", b'{"code": "ans = \'%s\'"}'),
])
def test_lone_surrogates_are_422_not_500(api, path, template):
    assert "surrogate" in error(raw_json(api, "POST", path, template % SURROGATE), 422)
    # Its UTF-8 form (which json.loads decodes with "surrogatepass") as well.
    raw = template % "x\udc00y".encode("utf-8", "surrogatepass")
    assert "surrogate" in error(raw_json(api, "POST", path, raw), 422)
    _assert_pool_intact(api)
    assert api.get("/v1/pools/Q").status_code == 404


def test_a_surrogate_pair_is_text_and_round_trips(api):
    r = raw_json(api, "POST", "/v1/pools/P/examples",
                 b'{"examples": [{"question": "smile \\ud83d\\ude00", "answer": "ans = 1", '
                 b'"metadata": {"why": "\\ud83d\\ude00"}}]}')
    assert r.status_code == 201, r.text
    assert r.json()["created"][0]["question"] == "smile \U0001F600"
    _assert_pool_intact(api, count=1)
    (line,) = api.get("/v1/pools/P/export").text.splitlines()
    assert strict_json(line)["metadata"]["why"] == "\U0001F600"


@pytest.mark.parametrize("line, needle", [
    (b'{"question": "q", "answer": "ans = 1", "metadata": {"x": NaN}}', "not finite"),
    (b'{"question": "q", "answer": "ans = 1", "extra": Infinity}', "not finite"),
    (b'{"question": "x\\ud800", "answer": "ans = 1"}', "surrogate"),
    (b'{"question": "q", "answer": "ans = 1", "metadata": ' + json.dumps(_nested(30)).encode()
     + b"}", "EXEMPLAR_MAX_METADATA_DEPTH"),
    (b'{"question": "q", "answer": "ans = 1", "metadata": ' + b"[" * 5000 + b"]" * 5000 + b"}",
     "nests too deep"),
    (b'{"question": "q", "answer": "ans = 1", "metadata": [1, 2]}', "must be an object"),
])
def test_imports_are_checked_like_the_api(api, line, needle):
    good = b'{"question": "fine", "answer": "ans = 2"}\n'
    r = api.post("/v1/pools/P/import", content=good + line + b"\n",
                 headers={"content-type": "application/x-ndjson"})
    assert needle in error(r, 422)
    _assert_pool_intact(api)  # the first bad record fails the whole file


def test_an_answer_that_cannot_be_written_leaves_no_row(services):
    """`commit_answer`, which every write of pools and examples answers with: the answer is
    serialized before the commit, so a failure there (a 500) rolls the insert back."""

    class Unwritable(BaseModel):
        name: str

        @field_serializer("name")
        def _boom(self, value: str) -> str:
            raise RuntimeError("cannot write this answer")

    with services.sessions() as session:
        session.add(Pool(name="ghost", domain="math", prompt_format="pot", version=0,
                         selection_params={}))
        session.flush()
        with pytest.raises(Exception, match="cannot write this answer"):
            commit_answer(session, Unwritable(name="ghost"))
        session.rollback()
    with services.sessions() as session:
        assert session.scalar(select(func.count()).select_from(Pool)
                              .where(Pool.name == "ghost")) == 0
