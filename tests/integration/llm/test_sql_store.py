"""The database store: cache rows and call rows survive across store instances (processes)."""

from __future__ import annotations

import pytest

from app.llm.sql_store import SqlLLMStore
from app.llm.store import CachedCompletion, CallRecord
from app.store.db import make_engine, make_sessionmaker
from app.store.migrate import upgrade


@pytest.fixture
def sessions(tmp_path):
    url = f"sqlite:///{tmp_path / 'llm.db'}"
    upgrade(url)
    engine = make_engine(url)
    yield make_sessionmaker(engine)
    engine.dispose()


def test_cache_round_trip_counts_hits(sessions):
    SqlLLMStore(sessions).cache_put("k" * 64, "m", CachedCompletion(" ans = 1", "stop", 12, 4),
                                    role="code_generation", prompt="Question: x", params={"max_tokens": 5})
    other = SqlLLMStore(sessions)
    assert other.cache_get("k" * 64) == CachedCompletion(" ans = 1", "stop", 12, 4)
    other.cache_get("k" * 64)
    from app.store.models import LlmCacheEntry

    with sessions() as s:
        assert s.get(LlmCacheEntry, "k" * 64).hits == 2
    assert other.cache_get("x" * 64) is None


def test_putting_the_same_key_twice_is_harmless(sessions):
    store = SqlLLMStore(sessions)
    entry = CachedCompletion("t", None, 1, 1)
    store.cache_put("a" * 64, "m", entry)
    store.cache_put("a" * 64, "m", entry, prompt=[{"role": "user", "content": "hi"}])
    assert store.cache_get("a" * 64) == entry


def test_usage_sums_calls_by_role_and_tag(sessions):
    store = SqlLLMStore(sessions)
    store.record(CallRecord("code_generation", "m", "completion", 100, 20, 50.0, False, "k", tag="run"))
    store.record(CallRecord("code_generation", "m", "completion", 0, 0, 1.0, True, "k", tag="run"))
    store.record(CallRecord("concept_extraction", "m", "chat", 0, 0, 5.0, False, None, ok=False, error="LLMTimeout"))
    everything = store.usage()
    code = everything.roles["code_generation"]
    assert (code.calls, code.cache_hits, code.cache_misses, code.prompt_tokens, code.completion_tokens) == (2, 1, 1, 100, 20)
    assert everything.roles["concept_extraction"].errors == 1
    assert sorted(store.usage(tag="run").roles) == ["code_generation"]
    assert everything.total.calls == 3
