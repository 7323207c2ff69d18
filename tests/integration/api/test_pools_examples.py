"""The example store over HTTP, against SQLite and PostgreSQL, with the real embedder."""

from __future__ import annotations

import json

import pytest

from app.config import get_settings

DATA = get_settings().paths.data_dir


def make_math_sandbox(client, name="p1", domain="math"):
    r = client.post("/v1/pools", json={"name": name, "domain": domain})
    assert r.status_code == 201, r.text
    return r.json()


def ex(q, a, **kw):
    return {"question": q, "answer": a, **kw}


def test_create_add_list_reports_embedding_dimension(client):
    make_math_sandbox(client)
    r = client.post("/v1/pools/p1/examples", json={"examples": [
        ex("How many apples?", "apples = 3\nans = apples * 2", metadata={"topic": "fruit"}),
        ex("How far?", "ans = 60 * 2"),
    ]})
    assert r.status_code == 201, r.text
    body = r.json()
    assert len(body["created"]) == 2 and body["duplicates"] == []
    assert body["created"][0]["complexity"] == 1
    page = client.get("/v1/pools/p1/examples").json()
    assert [e["question"] for e in page["items"]] == ["How many apples?", "How far?"]
    assert all(e["embedding"] == {"model": "all-MiniLM-L6-v2", "dim": 384, "question": None,
                                  "answer": None} for e in page["items"])
    one = client.get(f"/v1/pools/p1/examples/{page['items'][0]['id']}",
                     params={"include_embeddings": True}).json()
    assert len(one["embedding"]["question"]) == 384
    norm = sum(v * v for v in one["embedding"]["question"]) ** 0.5
    assert norm == pytest.approx(1.0, abs=1e-4)


def test_same_question_and_answer_twice_is_reported_not_duplicated(client):
    make_math_sandbox(client)
    first = client.post("/v1/pools/p1/examples", json={"examples": [ex("q", "ans = 1")]}).json()
    r = client.post("/v1/pools/p1/examples",
                    json={"examples": [ex("q", "ans = 1"), ex("q2", "ans = 2"), ex("q2", "ans = 2")]})
    body = r.json()
    assert [e["question"] for e in body["created"]] == ["q2"]
    assert body["duplicates"] == [{"index": 0, "existing_id": first["created"][0]["id"]},
                                  {"index": 2, "existing_id": None}]
    assert client.get("/v1/pools/p1").json()["example_count"] == 2


def test_pools_are_isolated(client):
    make_math_sandbox(client, "a")
    make_math_sandbox(client, "b")
    client.post("/v1/pools/a/examples", json={"examples": [ex("q", "ans = 1")]})
    r = client.post("/v1/pools/b/examples", json={"examples": [ex("q", "ans = 1")]})
    assert len(r.json()["created"]) == 1, "a duplicate in another pool is not a duplicate"
    a_id = client.get("/v1/pools/a/examples").json()["items"][0]["id"]
    assert client.get(f"/v1/pools/b/examples/{a_id}").status_code == 404
    assert client.delete(f"/v1/pools/b/examples/{a_id}").status_code == 404
    client.delete("/v1/pools/a")
    assert client.get("/v1/pools/b").json()["example_count"] == 1
    assert [p["name"] for p in client.get("/v1/pools").json()["items"]] == ["b"]


def test_filters_and_cursor_pagination(client):
    make_math_sandbox(client)
    items = [ex(f"q{i}", f"ans = {i}", metadata={"parity": "even" if i % 2 == 0 else "odd"},
                origin="augmented" if i >= 5 else "seed") for i in range(7)]
    client.post("/v1/pools/p1/examples", json={"examples": items})
    seen, cursor = [], None
    while True:
        params = {"limit": 3, **({"cursor": cursor} if cursor else {})}
        page = client.get("/v1/pools/p1/examples", params=params).json()
        seen += [e["question"] for e in page["items"]]
        cursor = page["next_cursor"]
        if not cursor:
            break
    assert seen == [f"q{i}" for i in range(7)]
    aug = client.get("/v1/pools/p1/examples", params={"origin": "augmented"}).json()["items"]
    assert [e["question"] for e in aug] == ["q5", "q6"]
    even = client.get("/v1/pools/p1/examples", params={"metadata": "parity:even"}).json()["items"]
    assert [e["question"] for e in even] == ["q0", "q2", "q4", "q6"]
    both = client.get("/v1/pools/p1/examples",
                      params={"metadata": "parity:even", "origin": "seed"}).json()["items"]
    assert [e["question"] for e in both] == ["q0", "q2", "q4"]


def test_delete_example(client):
    make_math_sandbox(client)
    eid = client.post("/v1/pools/p1/examples",
                      json={"examples": [ex("q", "ans = 1")]}).json()["created"][0]["id"]
    assert client.delete(f"/v1/pools/p1/examples/{eid}").status_code == 204
    assert client.get(f"/v1/pools/p1/examples/{eid}").status_code == 404


def test_import_pot_gsm8k_and_export_round_trip(client):
    make_math_sandbox(client, "gsm8k")
    r = client.post("/v1/pools/gsm8k/import", content=(DATA / "pot" / "gsm8k_prompts.jsonl").read_bytes())
    assert r.status_code == 200, r.text
    # two of PoT's own nine prompt programs name a variable they never set: not stored
    body = r.json()
    assert [(x["where"], x["reason"]) for x in body.pop("rejected")] == [
        ("line 2", "NameError: name 'num_of_blue_fiber' is not defined (line 2)"),
        ("line 4", "NameError: name 'num_of_chickens' is not defined (line 3)")]
    assert body == {"format": "jsonl", "records": 9, "created": 7, "duplicates": 0,
                    "header_set": False, "dry_run": False}
    again = client.post("/v1/pools/gsm8k/import", content=(DATA / "pot" / "gsm8k_prompts.jsonl").read_bytes())
    assert again.json()["created"] == 0 and again.json()["duplicates"] == 7
    exported = client.get("/v1/pools/gsm8k/export")
    assert exported.headers["content-type"].startswith("application/x-ndjson")
    lines = [json.loads(line) for line in exported.text.splitlines()]
    assert len(lines) == 7 and lines[0]["metadata"]["source_id"] == "pot-gsm8k-1"
    make_math_sandbox(client, "copy")
    back = client.post("/v1/pools/copy/import", content=exported.content).json()
    assert back["created"] == 7 and back["rejected"] == []


def test_import_svamp_and_cap(client):
    make_math_sandbox(client, "svamp")
    r = client.post("/v1/pools/svamp/import", content=(DATA / "pot" / "svamp_prompts.jsonl").read_bytes())
    assert r.json()["created"] == 7
    item = client.get("/v1/pools/svamp/examples", params={"limit": 1}).json()["items"][0]
    assert item["passage"].startswith("James bought")
    make_math_sandbox(client, "cap", domain="tabletop")
    r = client.post("/v1/pools/cap/import?format=cap",
                    content=(DATA / "cap" / "sim_tabletop_ui.txt").read_bytes())
    assert r.status_code == 200, r.text
    assert r.json()["created"] == 16 and r.json()["header_set"] is True
    pool = client.get("/v1/pools/cap").json()
    assert pool["prompt_format"] == "cap" and "robot control" in pool["prompt_header"]


@pytest.mark.parametrize("body, status, needle", [
    (b'{"examples": [', 400, "not valid JSON"),
    (json.dumps({"examples": [{"question": "", "answer": "ans = 1"}]}), 422, "question"),
    (json.dumps({"examples": [{"question": "q", "answer": 5}]}), 422, "answer"),
    (json.dumps({"examples": [{"question": "q", "answer": "a", "colour": 1}]}), 422, "unknown field"),
    (json.dumps({"examples": []}), 422, "examples"),
    (json.dumps({"examples": [{"question": "q", "answer": "x" * 150_000}]}), 422, "limit"),
    (json.dumps({"examples": [{"question": "q", "answer": "a"}] * 1001}), 422, "at most 1000"),
])
def test_bad_batches_get_a_4xx_naming_the_problem_and_write_nothing(client, body, status, needle):
    make_math_sandbox(client)
    r = client.post("/v1/pools/p1/examples", content=body,
                    headers={"content-type": "application/json"})
    assert r.status_code == status, r.text
    assert needle in r.json()["detail"]
    assert client.get("/v1/pools/p1").json()["example_count"] == 0


def test_unknown_pool_and_bad_pool_specs(client):
    r = client.post("/v1/pools/nope/examples", json={"examples": [ex("q", "a")]})
    assert r.status_code == 404 and "nope" in r.json()["detail"]
    assert client.post("/v1/pools", json={"name": "x", "domain": "poetry"}).status_code == 422
    assert client.post("/v1/pools", json={"name": "bad name!", "domain": "math"}).status_code == 422
    make_math_sandbox(client, "dup")
    r = client.post("/v1/pools", json={"name": "dup", "domain": "math"})
    assert r.status_code == 409 and "already exists" in r.json()["detail"]


def test_import_in_wrong_shape_writes_nothing(client):
    make_math_sandbox(client)
    good_then_bad = '{"question": "q1", "answer": "ans = 1"}\n{"question": "q2"}\n'
    r = client.post("/v1/pools/p1/import", content=good_then_bad)
    assert r.status_code == 422 and "line 2" in r.json()["detail"]
    r = client.post("/v1/pools/p1/import?format=cap", content=b"just some words")
    assert r.status_code == 422 and "objects" in r.json()["detail"]
    r = client.post("/v1/pools/p1/import", content=b"\xff\xfe\x00garbage")
    assert r.status_code == 422
    r = client.post("/v1/pools/p1/import?format=yaml", content=b'{"question": "q", "answer": "a"}')
    assert r.status_code == 422 and r.json()["field"] == "format" and "'jsonl'" in r.json()["detail"]
    assert client.get("/v1/pools/p1").json()["example_count"] == 0


def test_bad_cursor_and_filter(client):
    make_math_sandbox(client)
    assert client.get("/v1/pools/p1/examples", params={"cursor": "zzz"}).status_code == 422
    assert client.get("/v1/pools/p1/examples", params={"metadata": "nocolon"}).status_code == 422
    assert client.get("/v1/pools/p1/examples", params={"limit": 0}).status_code == 422


def test_health_and_readiness(client):
    assert client.get("/healthz").json() == {"status": "ok"}
    ready = client.get("/readyz")
    assert ready.status_code == 200, ready.text
    checks = ready.json()["checks"]
    assert checks["database"]["ok"] and checks["embedder"]["dim"] == 384
