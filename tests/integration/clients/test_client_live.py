"""exemplar_client (sync and async) against the service on loopback with API keys on: pools,
examples page by page, import and export, selection one question and many, the sandbox, the
review loop, a failed job retried, and the service's errors as exceptions with their detail and
field."""

from __future__ import annotations

import asyncio
import json

import pytest

from app.config import PROJECT_ROOT
from app.jobs.queue import JobQueue
from app.store.db import make_engine
from tests.integration.clients.helpers import admin_key, import_client_from_source

import_client_from_source()

from exemplar_client import (  # noqa: E402
    AsyncExemplarClient,
    AuthenticationError,
    ConflictError,
    ExemplarClient,
    NotFoundError,
    PermissionDeniedError,
    ValidationError,
    models,
)

SEEDS = [json.loads(line) for line in (PROJECT_ROOT / "app" / "seeds" / "math.jsonl").read_text().splitlines()
         if line.strip()]
NO_LLM = {"concept": 0, "similarity": 0}


@pytest.fixture(autouse=True)
def _keys_on(monkeypatch):
    monkeypatch.setenv("EXEMPLAR_AUTH", "on")


@pytest.fixture
def key(settings) -> str:
    return admin_key(settings.database.url)


def test_the_sync_client_through_a_users_flow(live_url, key):
    with pytest.raises(AuthenticationError):
        ExemplarClient(live_url, api_key="").list_pools()
    with ExemplarClient(live_url, api_key=key) as client:
        assert client.get_health().status == "ok"
        pool = client.create_pool(models.PoolIn(name="math", domain="math"))
        assert pool.name == "math" and pool.example_count == 0
        with pytest.raises(ConflictError) as err:
            client.create_pool(name="math", domain="math")
        assert err.value.field == "name"

        added = client.add_examples("math", [{"question": s["question"], "answer": s["answer"]}
                                             for s in SEEDS[:5]])
        assert len(added.created) == 5 and added.duplicates == []
        jsonl = "\n".join(json.dumps({"question": s["question"], "answer": s["answer"]}) for s in SEEDS[5:])
        imported = client.import_examples("math", jsonl)
        assert imported.created == len(SEEDS) - 5
        paged = list(client.iter_examples("math", limit=3))
        assert [e.question for e in paged] == [s["question"] for s in SEEDS]
        assert len(client.export_pool("math")) == len(SEEDS)
        first = client.get_example("math", paged[0].id)
        assert first.answer == SEEDS[0]["answer"]

        question = "A shop sells 12 pens a day for 5 days. How many pens?"
        chosen = client.select_examples(pool="math", question=question, weights=NO_LLM, exact_k=3)
        assert len(chosen.examples) == 3 and chosen.prompt.rstrip().endswith("return ans")
        batch = client.select_examples_batch(pool="math", questions=[question, "How many apples are left?"],
                                             weights=NO_LLM, exact_k=3)
        assert [e.id for e in batch.results[0].examples] == [e.id for e in chosen.examples]
        assert batch.embedding_calls == 1 and len(batch.results) == 2

        ran = client.execute_python("ans = 12 * 5", expected=60)
        assert ran.ans == 60 and ran.correct is True and ran.error is None
        crashed = client.execute_python("ans = 1 / 0")
        assert crashed.error is not None and crashed.error.type == "ZeroDivisionError"

        with pytest.raises(NotFoundError) as err:
            client.select_examples(pool="nope", question=question)
        assert err.value.field == "pool" and "nope" in err.value.detail
        with pytest.raises(ValidationError) as err:
            client.get_job("whatever", wait_s=6.9e16)
        assert err.value.field == "wait_s"

        reader = client.create_key("read", name="reader")
        with ExemplarClient(live_url, api_key=reader.key) as read_only:
            assert [p.name for p in read_only.list_pools().items] == ["math"]
            with pytest.raises(PermissionDeniedError):
                read_only.delete_pool("math")
        assert client.revoke_key(reader.id).revoked_at is not None
        client.delete_example("math", paged[0].id)
        assert client.get_pool("math").example_count == len(SEEDS) - 1


def test_the_review_loop_and_a_dry_run_import(live_url, key):
    with ExemplarClient(live_url, api_key=key) as client:
        client.create_pool(name="rev", domain="math")
        seeds = client.add_examples("rev", [{"question": s["question"], "answer": s["answer"]}
                                            for s in SEEDS[:3]]).created
        augmented = client.add_examples("rev", [{"question": s["question"], "answer": s["answer"],
                                                 "origin": "augmented"} for s in SEEDS[3:5]]).created
        aug_ids = [e.id for e in augmented]
        assert {e.review_state for e in augmented} == {"pending"}

        pool = client.update_pool("rev", require_approval=True)
        assert pool.require_approval is True and pool.review_counts == {"seed": 3, "pending": 2}
        pending = client.list_examples("rev", review_state="pending")
        assert [e.id for e in pending.items] == aug_ids
        chosen = client.select_examples(pool="rev", question="How many pens?", strategy="all")
        assert {e.id for e in chosen.examples} == {e.id for e in seeds}  # pending ones wait

        review = client.review_examples("rev", ids=[*aug_ids, seeds[0].id], state="approved",
                                        reason="checked by hand")
        assert sorted((c.id, c.previous, c.state) for c in review.changed) == \
            [(seeds[0].id, "seed", "approved")] + [(i, "pending", "approved") for i in aug_ids]
        assert review.unchanged == []
        chosen = client.select_examples(pool="rev", question="How many pens?", strategy="all")
        assert {e.id for e in chosen.examples} == {e.id for e in seeds} | set(aug_ids)

        edited = client.update_example("rev", aug_ids[0], models.ExamplePatch(
            answer="ans = 2 + 2", review_state="rejected", reason="wrong numbers"))
        assert edited.answer == "ans = 2 + 2" and edited.review_state == "rejected"
        with pytest.raises(ValidationError) as err:
            client.update_example("rev", aug_ids[1], answer="x = 1")  # sets no ans: fails the check
        assert err.value.status_code == 422 and err.value.detail
        assert client.get_example("rev", aug_ids[1]).answer == SEEDS[4]["answer"]
        history = client.example_events("rev", aug_ids[0])
        assert [e.action for e in history.items] == ["created", "approved", "edited"]
        last = history.items[-1]
        assert last.reason == "wrong numbers" and last.changes["review_state"] == \
            {"from": "approved", "to": "rejected"} and last.changes["answer"]["to"] == "ans = 2 + 2"
        with pytest.raises(NotFoundError):
            client.review_examples("rev", ids=[10 ** 9], state="approved")
        with pytest.raises(NotFoundError):
            client.example_events("rev", 10 ** 9)

        jsonl = "\n".join([json.dumps({"question": SEEDS[6]["question"], "answer": SEEDS[6]["answer"]}),
                           json.dumps({"question": "What is nothing?", "answer": "x = 1"})])
        dry = client.import_examples("rev", jsonl, dry_run=True)
        assert dry.dry_run is True and dry.records == 2 and dry.created == 1
        assert [r.question for r in dry.rejected or []] == ["What is nothing?"]
        assert client.get_pool("rev").example_count == 5  # nothing stored
        assert client.import_examples("rev", jsonl).created == 1
        assert client.get_pool("rev").example_count == 6


def test_a_failed_job_is_retried(live_url, key, settings):
    with ExemplarClient(live_url, api_key=key) as client:
        client.create_pool(name="jobs", domain="math")
        job = client.reembed_pool("jobs")
        with pytest.raises(ConflictError, match="only a failed job"):
            client.retry_job(job.id)  # queued, not failed
        engine = make_engine(settings.database.url)
        try:  # this test plays the worker: it takes the job and fails it
            queue = JobQueue(engine)
            lease = queue.claim("test-worker", lease_s=30)
            assert lease is not None and lease.job_id == job.id
            assert queue.fail(lease, {"type": "EmbedderDown", "message": "no embedder"})
        finally:
            engine.dispose()
        failed = client.get_job(job.id)
        assert failed.status == "failed"
        retried = client.retry_job(job.id)
        assert retried.status == "queued" and retried.max_attempts == failed.attempts + 1 == 2
        assert [(a.attempt, a.outcome) for a in retried.history or []] == [(1, "failed")]
        assert retried.history[0].error == {"type": "EmbedderDown", "message": "no embedder"}
        with pytest.raises(NotFoundError) as err:
            client.retry_job("no-such-job")
        assert err.value.field == "job_id"


def test_the_async_client(live_url, key):
    async def flow() -> None:
        async with AsyncExemplarClient(live_url, api_key=key) as client:
            await client.create_pool(name="asy", domain="math")
            await client.add_examples("asy", [{"question": s["question"], "answer": s["answer"]}
                                              for s in SEEDS[:4]])
            seen = [e.id async for e in client.iter_examples("asy", limit=3)]
            assert len(seen) == 4
            chosen = await client.select_examples(pool="asy", question="How many pens?", strategy="top_k")
            assert chosen.strategy == "top_k" and chosen.examples
            with pytest.raises(NotFoundError):
                await client.get_pool("missing")
            assert (await client.update_pool("asy", description="four seeds")).description == "four seeds"
            first = seen[0]
            await client.update_example("asy", first, review_state="rejected", reason="async")
            assert [e.id async for e in client.iter_examples("asy", review_state="rejected")] == [first]
            review = await client.review_examples("asy", ids=[first], state="approved")
            assert [(c.previous, c.state) for c in review.changed] == [("rejected", "approved")]
            events = await client.example_events("asy", first)
            assert [e.action for e in events.items][-2:] == ["rejected", "approved"]
            with pytest.raises(ConflictError):
                await client.retry_job((await client.reembed_pool("asy")).id)

    asyncio.run(flow())
