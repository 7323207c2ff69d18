"""The real embedded model (Gemma 3 270M under llama-cpp-python) on loopback."""

from __future__ import annotations

import json

import pytest

from app.config import get_settings
from app.llm import LLM, LLMProvider, MemoryLLMStore, OpenAICompatClient
from app.llm.sql_store import SqlLLMStore

pytestmark = pytest.mark.llm  # the real embedded model, every test

SHARED_DATA = get_settings().paths.data_dir


def pot_examples(n: int) -> list[dict]:
    path = SHARED_DATA / "pot" / "gsm8k_prompts.jsonl"
    if not path.exists():
        pytest.skip(f"{path} not found (the shared data sits beside the repository)")
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return rows[:n]


QUESTION = {"question": "Tom has 5 apples and buys 7 more. How many apples does he have now?"}


def test_real_completion_writes_code_and_reports_usage(llm):
    done = llm.run("code_pot", pot_examples(3), QUESTION, tag="t-completion")
    assert done.text.strip(), "the model wrote nothing"
    assert "\n\n" not in done.text  # cut at the template's stop
    assert done.usage.prompt_tokens > 100 and done.usage.completion_tokens > 0
    assert done.cached is False and done.role == "code_generation"


def test_second_identical_call_is_a_cache_hit(llm):
    first = llm.run("code_pot", pot_examples(2), QUESTION)
    second = llm.run("code_pot", pot_examples(2), QUESTION)
    assert (first.cached, second.cached) == (False, True)
    assert second.text == first.text
    total = llm.usage().total
    assert (total.cache_hits, total.cache_misses) == (1, 1)
    assert total.prompt_tokens == first.usage.prompt_tokens  # the hit cost nothing


def test_real_chat_completion_is_answered_and_counted(llm):
    # A base model has no chat template: the text may be empty; the call and its usage count.
    done = llm.chat([{"role": "user", "content": "Say hello."}], role="chat_probe", max_tokens=8)
    assert isinstance(done.text, str)
    assert done.usage.prompt_tokens > 0
    assert llm.usage().roles["chat_probe"].calls == 1


def test_usage_is_summed_per_role(llm):
    llm.run("concept_extraction", None, {"text": QUESTION["question"]})
    llm.run("zero_shot_answer", None, QUESTION)
    usage = llm.usage()
    assert set(usage.roles) == {"concept_extraction", "zero_shot_answer"}
    assert all(r.prompt_tokens > 0 and r.completion_tokens >= 0 for r in usage.roles.values())
    assert usage.total.prompt_tokens == sum(r.prompt_tokens for r in usage.roles.values())


def test_cache_and_accounting_in_the_database(embedded_llm_server, tmp_path):
    from app.store.db import make_engine, make_sessionmaker
    from app.store.migrate import upgrade

    url = f"sqlite:///{tmp_path / 'llm.db'}"
    upgrade(url)
    engine = make_engine(url)
    sessions = make_sessionmaker(engine)
    client = OpenAICompatClient(embedded_llm_server.base_url, timeout_s=120, max_concurrency=1)
    with LLM(client, model=embedded_llm_server.model, store=SqlLLMStore(sessions), dialect="llama_cpp") as llm:
        first = llm.run("code_pot", pot_examples(1), QUESTION, tag="db-run")
    # a new instance (another process, say) finds the completion in the database
    client = OpenAICompatClient(embedded_llm_server.base_url, timeout_s=120, max_concurrency=1)
    with LLM(client, model=embedded_llm_server.model, store=SqlLLMStore(sessions), dialect="llama_cpp") as llm:
        second = llm.run("code_pot", pot_examples(1), QUESTION, tag="db-run")
        usage = llm.usage(tag="db-run").roles["code_generation"]
    engine.dispose()
    assert second.cached and second.text == first.text
    assert (usage.calls, usage.cache_hits, usage.prompt_tokens) == (2, 1, first.usage.prompt_tokens)


def test_settings_without_endpoint_start_and_stop_the_embedded_model():
    pytest.importorskip("llama_cpp")

    from app.config import LLMSettings

    provider = LLMProvider(LLMSettings(base_url=None, embedded_startup_timeout_s=180.0),
                           store=MemoryLLMStore())
    llm = provider.get()
    server_stop = llm._on_close[0]
    server = server_stop.__self__
    try:
        assert server.running and server.base_url.startswith("http://127.0.0.1:")
        assert provider.endpoint == server.base_url
        done = llm.complete("Question: 2 + 2?\n# Python code, return ans\n", role="probe", stop=["\n\n"], max_tokens=16)
        assert done.usage.completion_tokens > 0
    finally:
        provider.close()
    assert not server.running


def test_a_looping_answer_is_cut_and_counted_by_the_real_server(embedded_llm_server):
    client = OpenAICompatClient(embedded_llm_server.base_url, timeout_s=120, max_concurrency=1)
    prompt = "# the same line, forty times\n" + "cost_of_t_shirt = 36\n" * 6
    with LLM(client, model=embedded_llm_server.model, dialect="llama_cpp", cut_loops=True) as cut, \
            LLM(client, model=embedded_llm_server.model, dialect="llama_cpp", cut_loops=False) as plain:
        whole = plain.complete(prompt, role="probe", max_tokens=96, cache=False)
        done = cut.complete(prompt, role="probe", max_tokens=96, cache=False)
    assert whole.finish_reason == "length" and whole.text.startswith("cost_of_t_shirt = 36\n" * 3)
    assert done.finish_reason == "cut" and done.text == "cost_of_t_shirt = 36\n"
    # the server stopped early: fewer tokens generated, counted by its own tokenizer
    assert 0 < done.usage.completion_tokens < whole.usage.completion_tokens
    assert abs(done.usage.prompt_tokens - whole.usage.prompt_tokens) <= 1
