"""exemplar_client's own logic over a scripted transport (httpx.MockTransport): retries of
429/503 after Retry-After, errors as exceptions with detail and field, cursor paging, job
waiting within the server's wait, request bodies checked before sending."""

from __future__ import annotations

import asyncio
import json
import sys
from pathlib import Path

import httpx
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "clients" / "python" / "src"))

from exemplar_client import (  # noqa: E402
    AsyncExemplarClient,
    ConflictError,
    ExemplarClient,
    JobFailedError,
    JobTimeoutError,
    NotFoundError,
    RateLimitedError,
    ServerError,
    ValidationError,
    models,  # noqa: E402
)
from exemplar_client import client as client_module  # noqa: E402

POOL = {"name": "p", "domain": "math", "prompt_format": "pot", "description": None,
        "prompt_header": None, "selection_params": {}, "example_count": 0,
        "created_at": "2026-01-01T00:00:00Z"}


def job(status: str, **extra) -> dict:
    return {"id": "j1", "kind": "tabletop", "status": status, "attempts": 1, "max_attempts": 3,
            "cancel_requested": False, **extra}


def example(i: int) -> dict:
    return {"id": i, "pool": "p", "question": f"q{i}", "answer": "ans = 1", "passage": None,
            "metadata": {}, "origin": "seed", "parent_id": None, "stage": None, "iteration": None,
            "complexity": 1, "concepts": None, "expected_output": None,
            "embedding": {"model": "all-MiniLM-L6-v2", "dim": 384}, "created_at": "2026-01-01T00:00:00Z"}


class Script:
    """Answers requests in order; records them."""

    def __init__(self, *answers: httpx.Response) -> None:
        self.answers = list(answers)
        self.requests: list[httpx.Request] = []

    def __call__(self, request: httpx.Request) -> httpx.Response:
        self.requests.append(request)
        return self.answers.pop(0)


@pytest.fixture
def sleeps(monkeypatch) -> list[float]:
    slept: list[float] = []
    monkeypatch.setattr(client_module.time, "sleep", slept.append)
    return slept


def make(script: Script, **kw) -> ExemplarClient:
    return ExemplarClient("http://svc", api_key="exk_test", transport=httpx.MockTransport(script), **kw)


def test_429_and_503_are_retried_after_retry_after(sleeps):
    script = Script(httpx.Response(429, headers={"Retry-After": "7"}, json={"detail": "slow down", "field": None}),
                    httpx.Response(503, headers={"Retry-After": "2"}, json={"detail": "db restarting", "field": None}),
                    httpx.Response(200, json={"items": [POOL]}))
    pools = make(script).list_pools()
    assert [p.name for p in pools.items] == ["p"]
    assert sleeps == [7.0, 2.0]
    assert all(r.headers["authorization"] == "Bearer exk_test" for r in script.requests)


def test_retries_end_in_an_error_with_the_services_detail(sleeps):
    busy = {"detail": "too many requests for this key; retry in 3 s", "field": None}
    script = Script(*[httpx.Response(429, json=busy) for _ in range(3)])
    with pytest.raises(RateLimitedError) as err:
        make(script, max_retries=2, backoff_s=1.0).list_pools()
    assert err.value.status_code == 429 and err.value.detail == busy["detail"]
    assert len(script.requests) == 3 and len(sleeps) == 2 and all(0 < s <= 4 for s in sleeps)


def test_an_error_carries_detail_and_field_and_is_not_retried(sleeps):
    script = Script(httpx.Response(404, json={"detail": "no pool named 'x'", "field": "pool"}))
    with pytest.raises(NotFoundError) as err:
        make(script).get_pool("x")
    assert (err.value.detail, err.value.field) == ("no pool named 'x'", "pool") and sleeps == []
    script = Script(httpx.Response(500, text="oops"))
    with pytest.raises(ServerError):
        make(script).get_pool("x")


def test_a_422_lists_every_problem():
    body = {"detail": "examples.0.answer: field required", "field": "examples.0.answer",
            "errors": [{"field": "examples.0.answer", "message": "field required", "type": "missing"}]}
    with pytest.raises(ValidationError) as err:
        make(Script(httpx.Response(422, json=body))).add_examples("p", [{"question": "q", "answer": "a"}])
    assert err.value.field == "examples.0.answer" and err.value.errors[0].type == "missing"


def test_a_body_is_checked_against_the_model_before_sending():
    script = Script()
    with pytest.raises(Exception, match="unknown_knob"):
        make(script).select_examples(pool="p", question="q", unknown_knob=1)
    assert script.requests == []


def test_iter_examples_follows_the_cursor():
    script = Script(httpx.Response(200, json={"items": [example(1), example(2)], "next_cursor": "c2"}),
                    httpx.Response(200, json={"items": [example(3)], "next_cursor": None}))
    got = [e.id for e in make(script).iter_examples("p", limit=2, origin="seed")]
    assert got == [1, 2, 3]
    assert script.requests[1].url.params["cursor"] == "c2"
    assert script.requests[0].url.params["limit"] == "2" and script.requests[0].url.params["origin"] == "seed"


def test_wait_for_long_polls_within_the_servers_wait():
    spec = {"paths": {"/v1/jobs/{job_id}": {"get": {"parameters": [
        {"name": "wait_s", "in": "query", "schema": {"type": "number", "minimum": 0, "maximum": 30}}]}}}}
    script = Script(httpx.Response(200, json=spec), httpx.Response(200, json=job("running")),
                    httpx.Response(200, json=job("succeeded", result={"success": True})))
    done = make(script).wait_for(models.JobOut.model_validate(job("queued")))
    assert done.status == "succeeded" and done.result == {"success": True}
    assert [r.url.params.get("wait_s") for r in script.requests[1:]] == ["30.0", "30.0"]


def test_wait_for_gives_up_and_raises_on_failure(sleeps):
    script = Script(httpx.Response(200, json=job("running")))
    with pytest.raises(JobTimeoutError):
        make(script, poll_s=0.01).wait_for("j1", timeout_s=0.0)
    failed = job("failed", error={"type": "ProgramTimeout", "message": "too slow"})
    script = Script(httpx.Response(200, json=failed))
    with pytest.raises(JobFailedError, match="ProgramTimeout"):
        make(script).wait_for("j1", raise_on_failure=True)


def test_execute_answers_parse_by_status():
    out = {"ans": 60.0, "stdout": "", "error": None, "duration_ms": 1.0, "correct": True}
    script = Script(httpx.Response(200, json=out), httpx.Response(201, json=job("succeeded")),
                    httpx.Response(202, json=job("queued")))
    c = make(script)
    assert c.execute_python("ans = 60", expected=60).correct is True
    assert c.execute_tabletop("say('hi')", scene={"objects": []}, wait=True).status == "succeeded"
    assert c.execute_tabletop("say('hi')", scene={"objects": []}).status == "queued"
    sent = [json.loads(r.content) for r in script.requests]
    assert sent[0] == {"kind": "python", "code": "ans = 60", "expected": 60}
    assert sent[1]["kind"] == "tabletop" and script.requests[1].url.params["wait"] == "true"


def test_select_batch_takes_plain_question_strings():
    answer = {"pool": "p", "strategy": "top_k", "results": [], "embedding_calls": 1, "llm_calls": 0,
              "timings_ms": {}}
    script = Script(httpx.Response(200, json=answer))
    make(script).select_examples_batch(pool="p", strategy="top_k", questions=["a?", {"question": "b?"}])
    assert json.loads(script.requests[0].content)["questions"] == [{"question": "a?"}, {"question": "b?"}]


def test_the_async_client_retries_and_raises_alike(monkeypatch):
    slept: list[float] = []

    async def fake_sleep(s: float) -> None:
        slept.append(s)

    monkeypatch.setattr(client_module.asyncio, "sleep", fake_sleep)
    script = Script(httpx.Response(503, headers={"Retry-After": "1"}, json={"detail": "busy", "field": None}),
                    httpx.Response(200, json=POOL),
                    httpx.Response(409, json={"detail": "a pool named 'p' exists", "field": "name"}))

    async def run():
        async with AsyncExemplarClient("http://svc", transport=httpx.MockTransport(script)) as c:
            assert (await c.get_pool("p")).name == "p"
            with pytest.raises(Exception) as err:
                await c.create_pool(name="p", domain="math")
            return err.value

    err = asyncio.run(run())
    assert slept == [1.0] and err.status_code == 409 and err.field == "name"


def test_the_review_operations_send_only_the_fields_given_and_parse_their_answers():
    event = {"id": 1, "example_id": 3, "actor": "key k1", "action": "approved",
             "changes": {"review_state": {"from": "pending", "to": "approved"}}, "reason": "checked",
             "created_at": "2026-01-01T00:00:00Z"}
    script = Script(httpx.Response(200, json={**POOL, "require_approval": True}),
                    httpx.Response(200, json={**example(3), "review_state": "approved"}),
                    httpx.Response(200, json={"changed": [{"id": 4, "previous": "pending", "state": "rejected"}],
                                              "unchanged": [3]}),
                    httpx.Response(200, json={"items": [event]}))
    c = make(script)
    assert c.update_pool("p", require_approval=True).require_approval is True
    edited = c.update_example("p", 3, models.ExamplePatch(review_state="approved", reason="checked"))
    assert edited.review_state == "approved"
    review = c.review_examples("p", {"ids": [3, 4], "state": "rejected"})
    assert review.changed[0].previous == "pending" and review.unchanged == [3]
    events = c.example_events("p", 3)
    assert events.items[0].changes["review_state"]["to"] == "approved"
    sent = [(r.method, r.url.path, json.loads(r.content) if r.content else None) for r in script.requests]
    assert sent == [("PATCH", "/v1/pools/p", {"require_approval": True}),
                    ("PATCH", "/v1/pools/p/examples/3", {"review_state": "approved", "reason": "checked"}),
                    ("POST", "/v1/pools/p/review", {"ids": [3, 4], "state": "rejected"}),
                    ("GET", "/v1/pools/p/examples/3/events", None)]


def test_a_patch_or_review_body_is_checked_before_sending():
    script = Script()
    with pytest.raises(Exception, match="domain"):
        make(script).update_pool("p", domain="tabletop")  # not a field a pool may change
    with pytest.raises(Exception, match="state"):
        make(script).review_examples("p", ids=[1], state="seed")
    assert script.requests == []


def test_import_dry_run_and_list_by_review_state_are_query_parameters():
    report = {"format": "jsonl", "records": 2, "created": 1, "duplicates": 0, "header_set": False,
              "rejected": [{"where": "line 2", "question": "q", "reason": "ans is not set"}],
              "dry_run": True}
    script = Script(httpx.Response(200, json=report),
                    httpx.Response(200, json={"items": [example(1)], "next_cursor": None}),
                    httpx.Response(200, json={**report, "dry_run": False}))
    c = make(script)
    out = c.import_examples("p", '{"question": "q", "answer": "x = 1"}\n', dry_run=True)
    assert out.dry_run is True and out.rejected[0].where == "line 2"
    assert [e.id for e in c.iter_examples("p", review_state="pending")] == [1]
    c.import_examples("p", "")
    assert script.requests[0].url.params["dry_run"] == "true"
    assert script.requests[1].url.params["review_state"] == "pending"
    assert "dry_run" not in script.requests[2].url.params


def test_retry_job_posts_and_a_conflict_raises():
    retried = job("queued", max_attempts=2, history=[
        {"attempt": 1, "worker_id": "w1", "outcome": "failed", "error": {"type": "X", "message": "boom"},
         "started_at": "2026-01-01T00:00:00Z", "finished_at": "2026-01-01T00:00:01Z"}])
    script = Script(httpx.Response(200, json=retried),
                    httpx.Response(409, json={"detail": "job j1 is queued; only a failed job can be retried",
                                              "field": None}))
    c = make(script)
    out = c.retry_job("j1")
    assert out.max_attempts == 2 and out.history[0].outcome == "failed"
    with pytest.raises(ConflictError, match="only a failed job"):
        c.retry_job("j1")
    assert [(r.method, r.url.path) for r in script.requests] == [("POST", "/v1/jobs/j1/retry")] * 2


def test_the_async_client_has_the_review_and_retry_operations():
    script = Script(httpx.Response(200, json={"changed": [], "unchanged": [1]}),
                    httpx.Response(200, json=job("queued")),
                    httpx.Response(200, json={"items": []}))

    async def run():
        async with AsyncExemplarClient("http://svc", transport=httpx.MockTransport(script)) as c:
            assert (await c.review_examples("p", ids=[1], state="approved")).unchanged == [1]
            assert (await c.retry_job("j1")).status == "queued"
            assert (await c.example_events("p", 1)).items == []

    asyncio.run(run())
    assert [r.url.path for r in script.requests] == ["/v1/pools/p/review", "/v1/jobs/j1/retry",
                                                     "/v1/pools/p/examples/1/events"]
