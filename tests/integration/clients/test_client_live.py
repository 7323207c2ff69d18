"""exemplar_client (sync and async) against the service on loopback with API keys on: pools,
examples page by page, import and export, selection one question and many, the sandbox, and
the service's errors as exceptions with their detail and field."""

from __future__ import annotations

import asyncio
import json

import pytest

from app.config import PROJECT_ROOT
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
    return admin_key(settings.database_url)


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

    asyncio.run(flow())
