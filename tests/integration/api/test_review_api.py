"""The review loop over HTTP as a client sees it (uvicorn on loopback, real sandbox, real
embedder, SQLite and PostgreSQL): review states, approval before selection, PATCH with
re-embedding and re-checking, bulk decisions, the history of every change, and imports checked
against the pool's domain (with ?dry_run)."""

from __future__ import annotations

import json

import httpx
import pytest

SEEDS = [
    {"question": "Tom has 3 boxes of 4 pens. How many pens does he have?",
     "answer": "boxes = 3\nper_box = 4\nans = boxes * per_box"},
    {"question": "A cake costs $5. How much do 6 cakes cost?",
     "answer": "price = 5\ncakes = 6\nans = price * cakes"},
]
AUGMENTED = [
    {"question": "Tom owns 3 boxes holding 4 pens each. How many pens in all?",
     "answer": "boxes = 3\npens_each = 4\nans = boxes * pens_each", "origin": "augmented",
     "stage": 1, "iteration": 0},
    {"question": "Six cakes at $5 each cost how much?",
     "answer": "cakes = 6\ncost = 5\nans = cakes * cost", "origin": "augmented",
     "stage": 1, "iteration": 0},
]


@pytest.fixture
def http(live_url):
    with httpx.Client(base_url=live_url, timeout=120) as c:
        yield c


def make_math_sandbox(http, name="m", **options):
    r = http.post("/v1/pools", json={"name": name, "domain": options.pop("domain", "math"),
                                     **options})
    assert r.status_code == 201, r.text
    return r.json()


def add(http, pool, examples):
    r = http.post(f"/v1/pools/{pool}/examples", json={"examples": examples})
    assert r.status_code == 201, r.text
    return [e["id"] for e in r.json()["created"]]


def selected(http, pool, question="How many pens?"):
    r = http.post("/v1/select", json={"pool": pool, "question": question, "strategy": "all"})
    assert r.status_code == 200, r.text
    return sorted(e["id"] for e in r.json()["examples"])


def test_approval_gates_what_selection_uses(http):
    pool = make_math_sandbox(http, require_approval=True)
    assert pool["require_approval"] is True
    seeds = add(http, "m", SEEDS)
    augmented = add(http, "m", AUGMENTED)
    states = {e["id"]: e["review_state"] for e in
              http.get("/v1/pools/m/examples").json()["items"]}
    assert states == {**{i: "seed" for i in seeds}, **{i: "pending" for i in augmented}}
    assert http.get("/v1/pools/m").json()["review_counts"] == {"seed": 2, "pending": 2}
    assert selected(http, "m") == seeds  # pending examples wait for approval

    r = http.post("/v1/pools/m/review", json={"ids": [augmented[0]], "state": "approved",
                                              "reason": "reads well"})
    assert r.status_code == 200, r.text
    assert r.json() == {"changed": [{"id": augmented[0], "previous": "pending",
                                     "state": "approved"}], "unchanged": []}
    assert selected(http, "m") == sorted(seeds + [augmented[0]])

    # a pool that does not require approval selects pending ones, never rejected ones
    assert http.patch("/v1/pools/m", json={"require_approval": 0}).status_code == 422
    r = http.patch("/v1/pools/m", json={"require_approval": False})
    assert r.status_code == 200 and r.json()["require_approval"] is False
    assert selected(http, "m") == sorted(seeds + augmented)
    http.post("/v1/pools/m/review", json={"ids": [seeds[1], augmented[1]], "state": "rejected"})
    assert selected(http, "m") == [seeds[0], augmented[0]]
    pending = http.get("/v1/pools/m/examples", params={"review_state": "rejected"}).json()
    assert sorted(e["id"] for e in pending["items"]) == sorted([seeds[1], augmented[1]])
    # top_k over the same pool: the candidates come from the same filtered set
    r = http.post("/v1/select", json={"pool": "m", "question": "cakes at $5", "strategy": "top_k",
                                      "max_examples": 4})
    assert {e["id"] for e in r.json()["examples"]} <= {seeds[0], augmented[0]}


def test_bulk_review_is_all_or_nothing_and_seeds_stay_seeds(http):
    make_math_sandbox(http)
    seeds = add(http, "m", SEEDS)
    augmented = add(http, "m", AUGMENTED)
    r = http.post("/v1/pools/m/review", json={"ids": [augmented[0], 999_999], "state": "approved"})
    assert r.status_code == 404 and r.json()["field"] == "ids" and "999999" in r.json()["detail"]
    assert http.get(f"/v1/pools/m/examples/{augmented[0]}").json()["review_state"] == "pending"
    r = http.post("/v1/pools/m/review", json={"ids": [seeds[0], augmented[0]], "state": "pending"})
    assert r.json() == {"changed": [], "unchanged": [seeds[0], augmented[0]]}
    # a seed approved, then set back to seed: both decisions are in its history
    http.post("/v1/pools/m/review", json={"ids": [seeds[0]], "state": "approved"})
    r = http.patch(f"/v1/pools/m/examples/{seeds[0]}", json={"review_state": "seed"})
    assert r.status_code == 200 and r.json()["review_state"] == "seed"
    events = http.get(f"/v1/pools/m/examples/{seeds[0]}/events")
    assert events.status_code == 200, events.text
    assert [e["action"] for e in events.json()["items"]] == ["created", "approved", "seed"]
    for body in ({"ids": [], "state": "approved"}, {"ids": [1], "state": "seed"},
                 {"ids": [1], "state": "approved", "extra": 1}):
        r = http.post("/v1/pools/m/review", json=body)
        assert r.status_code == 422, (body, r.text)
        assert {"detail", "field"} <= set(r.json())


def test_patch_reembeds_rechecks_and_keeps_the_history(http):
    make_math_sandbox(http)
    seed, = add(http, "m", SEEDS[:1])
    aug, = add(http, "m", AUGMENTED[:1])
    before = http.get(f"/v1/pools/m/examples/{aug}", params={"include_embeddings": True}).json()

    # a new question is embedded again: the example now tops a query it did not before
    new_question = "A farmer plants 3 rows of 4 trees. How many trees?"
    r = http.patch(f"/v1/pools/m/examples/{aug}", json={"question": new_question,
                                                        "reason": "clearer"})
    assert r.status_code == 200, r.text
    after = http.get(f"/v1/pools/m/examples/{aug}", params={"include_embeddings": True}).json()
    assert after["question"] == new_question
    assert after["embedding"]["question"] != before["embedding"]["question"]
    assert after["embedding"]["answer"] == before["embedding"]["answer"]
    top = http.post("/v1/select", json={"pool": "m", "question": "How many trees does the farmer "
                                        "plant?", "strategy": "top_k", "max_examples": 1}).json()
    assert [e["id"] for e in top["examples"]] == [aug]

    # an answer that does not run is refused with the reason, and nothing changes
    r = http.patch(f"/v1/pools/m/examples/{aug}", json={"answer": "rows = 3\nans = rows / 0"})
    assert r.status_code == 422 and r.json()["field"] == "answer"
    assert "ZeroDivisionError" in r.json()["detail"]
    r = http.patch(f"/v1/pools/m/examples/{aug}", json={"answer": "rows = 3\ntrees = rows * 4"})
    assert r.status_code == 422 and "did not set ans" in r.json()["detail"]
    assert http.get(f"/v1/pools/m/examples/{aug}").json()["answer"] == AUGMENTED[0]["answer"]

    r = http.patch(f"/v1/pools/m/examples/{aug}", json={
        "answer": "rows = 3\nper_row = 4\ntrees = rows * per_row\nans = trees",
        "expected_output": 12, "review_state": "approved"})
    assert r.status_code == 200, r.text
    assert r.json()["complexity"] == 3 and r.json()["review_state"] == "approved"
    assert r.json()["expected_output"] == 12

    # the edit may not turn it into a copy of another example
    r = http.patch(f"/v1/pools/m/examples/{aug}", json={"question": SEEDS[0]["question"],
                                                        "answer": SEEDS[0]["answer"]})
    assert r.status_code == 409, r.text
    for body in ({}, {"reason": "only a reason"}, {"review_state": "seed"}, {"question": "  "},
                 {"colour": "red"}):
        r = http.patch(f"/v1/pools/m/examples/{aug}", json=body)
        assert r.status_code == 422, (body, r.text)
    r = http.patch(f"/v1/pools/m/examples/{seed}", json={"review_state": "pending"})
    assert r.status_code == 422 and r.json()["field"] == "review_state"
    assert http.patch("/v1/pools/m/examples/999999", json={"question": "q?"}).status_code == 404

    events = http.get(f"/v1/pools/m/examples/{aug}/events").json()["items"]
    assert [e["action"] for e in events] == ["created", "edited", "edited"]
    created, renamed, reanswered = events
    assert created["changes"]["review_state"] == {"from": None, "to": "pending"}
    assert renamed["changes"] == {"question": {"from": AUGMENTED[0]["question"],
                                               "to": new_question}}
    assert renamed["reason"] == "clearer" and renamed["actor"].startswith("anonymous (127.0.0.1")
    assert set(reanswered["changes"]) == {"answer", "expected_output", "review_state"}
    assert reanswered["changes"]["review_state"] == {"from": "pending", "to": "approved"}
    assert all(e["created_at"].endswith("Z") or "+00:00" in e["created_at"] for e in events)

    # a state-only change is recorded as the decision; deleting keeps the history
    http.patch(f"/v1/pools/m/examples/{aug}", json={"review_state": "rejected", "reason": "dup"})
    assert http.delete(f"/v1/pools/m/examples/{seed}").status_code == 204
    actions = [e["action"] for e in http.get(f"/v1/pools/m/examples/{aug}/events").json()["items"]]
    assert actions[-1] == "rejected"
    gone = http.get(f"/v1/pools/m/examples/{seed}/events")
    assert gone.status_code == 200, gone.text  # its history outlives it
    assert [e["action"] for e in gone.json()["items"]] == ["created", "deleted"]
    assert http.get("/v1/pools/m/examples/999999/events").status_code == 404


def test_math_imports_store_only_programs_that_run_and_set_ans(http):
    make_math_sandbox(http)
    lines = [
        {"question": "Natalia sold clips to 48 friends in April, and half as many in May. How "
                     "many clips did she sell?",
         "answer": "Natalia sold 48/2 = <<48/2=24>>24 clips in May.\n#### 72"},
        SEEDS[0],
        {"question": "q crash", "answer": "x = 1\nans = x / 0"},
        {"question": "q no ans", "answer": "total = 3 + 4"},
        SEEDS[1],
    ]
    body = "\n".join(json.dumps(line) for line in lines[:2]) + "\n\n" + "\n".join(
        json.dumps(line) for line in lines[2:]) + "\n"
    dry = http.post("/v1/pools/m/import", params={"dry_run": "true"}, content=body)
    assert dry.status_code == 200, dry.text
    report = dry.json()
    assert report["dry_run"] is True and report["records"] == 5 and report["created"] == 2
    assert [(r["where"], r["reason"].split(":")[0]) for r in report["rejected"]] == [
        ("line 1", "SyntaxError"), ("line 4", "ZeroDivisionError"), ("line 5", "NoAnswer")]
    assert "line 2" in report["rejected"][1]["reason"]  # the program's own line
    assert http.get("/v1/pools/m").json()["example_count"] == 0

    real = http.post("/v1/pools/m/import", content=body).json()
    assert real["dry_run"] is False and real["created"] == 2
    assert real["rejected"] == report["rejected"]
    stored = http.get("/v1/pools/m/examples").json()["items"]
    assert sorted(e["question"] for e in stored) == sorted(s["question"] for s in SEEDS)
    again = http.post("/v1/pools/m/import", params={"dry_run": True}, content=body).json()
    assert again["created"] == 0 and again["duplicates"] == 2


def test_tabletop_imports_must_parse(http):
    make_math_sandbox(http, "t", domain="tabletop")
    text = ("objects = ['red block', 'blue bowl']\n# put the red block in the blue bowl.\n"
            "put_first_on_second('red block', 'blue bowl')\n"
            "objects = ['red block', 'blue bowl']\n# stack them.\n"
            "put_first_on_second('red block', 'blue bowl'\n")
    r = http.post("/v1/pools/t/import", params={"format": "cap"}, content=text)
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["created"] == 1 and len(body["rejected"]) == 1
    assert body["rejected"][0]["where"] == "line 4"
    assert body["rejected"][0]["reason"].startswith("SyntaxError")
