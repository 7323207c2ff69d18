"""The service on top of the client: request bodies, cache, token accounting, stops, chat."""

from __future__ import annotations

from app.llm import LLM, MemoryLLMStore, OpenAICompatClient
from app.llm.store import cache_key


def make_llm(url: str, **kwargs) -> tuple[LLM, MemoryLLMStore]:
    store = MemoryLLMStore()
    client = OpenAICompatClient(url, timeout_s=3, retries=0)
    return LLM(client, model="fake-model", store=store, **kwargs), store


def test_second_identical_call_is_a_cache_hit_and_costs_no_tokens(fake_server):
    llm, store = make_llm(fake_server.base_url)
    first = llm.complete("Question: 1?", role="code_generation", stop=["\n\n"], max_tokens=8)
    second = llm.complete("Question: 1?", role="code_generation", stop=["\n\n"], max_tokens=8)
    assert (first.cached, second.cached) == (False, True)
    assert second.text == first.text and second.usage == first.usage
    assert fake_server.connections == 1
    total = store.usage().total
    assert (total.cache_hits, total.cache_misses, total.prompt_tokens, total.completion_tokens) == (1, 1, 7, 3)


def test_different_parameters_miss_the_cache(fake_server):
    llm, _ = make_llm(fake_server.base_url)
    llm.complete("p", role="r", max_tokens=8)
    llm.complete("p", role="r", max_tokens=9)
    assert fake_server.connections == 2


def test_sampled_calls_are_not_cached_unless_asked(fake_server):
    llm, _ = make_llm(fake_server.base_url)
    llm.complete("p", role="r", max_tokens=8, temperature=0.7)
    llm.complete("p", role="r", max_tokens=8, temperature=0.7)
    assert fake_server.connections == 2
    llm.complete("p", role="r", max_tokens=8, temperature=0.7, seed=3, cache=True)
    llm.complete("p", role="r", max_tokens=8, temperature=0.7, seed=3, cache=True)
    assert fake_server.connections == 3


def test_usage_sums_by_role_and_tag(fake_server):
    llm, _ = make_llm(fake_server.base_url)
    llm.complete("a", role="concept_extraction", max_tokens=4, tag="run-1")
    llm.complete("b", role="code_generation", max_tokens=4, tag="run-1")
    llm.complete("c", role="code_generation", max_tokens=4, tag="run-2")
    run1 = llm.usage(tag="run-1")
    assert sorted(run1.roles) == ["code_generation", "concept_extraction"]
    assert run1.total.prompt_tokens == 14
    assert llm.usage().roles["code_generation"].calls == 2


def test_openai_dialect_sends_only_standard_fields(fake_server):
    llm, _ = make_llm(fake_server.base_url)
    llm.complete("p", role="r", stop=["\n"], max_tokens=5, repeat_penalty=1.0)
    (body,) = fake_server.bodies
    assert set(body) == {"model", "prompt", "max_tokens", "temperature", "stop"}
    assert body["model"] == "fake-model"


def test_llama_cpp_dialect_turns_off_repeat_penalty_and_keeps_prompt_cache(fake_server):
    llm, _ = make_llm(fake_server.base_url, dialect="llama_cpp")
    llm.complete("p", role="r", max_tokens=5)
    (body,) = fake_server.bodies
    assert body["repeat_penalty"] == 1.0 and body["cache_prompt"] is True


def test_extra_body_is_merged(fake_server):
    llm, _ = make_llm(fake_server.base_url, extra_body={"top_k": 1})
    llm.complete("p", role="r", max_tokens=5)
    assert fake_server.bodies[0]["top_k"] == 1


def test_text_is_cut_at_stop_when_the_server_ignores_it(fake_server):
    llm, _ = make_llm(fake_server.base_url)
    assert llm.complete("p", role="r", stop=["\n\n"], max_tokens=5).text == " 42"


def test_run_renders_the_template_with_its_stops(fake_server):
    llm, store = make_llm(fake_server.base_url)
    done = llm.run("code_pot", [{"question": "1+1?", "answer": "ans = 2"}], {"question": "2+2?"})
    body = fake_server.bodies[0]
    assert body["prompt"].endswith("Question: 2+2?\n# Python code, return ans\n")
    assert body["stop"] == ["\n\n", "\nQuestion:"] and body["max_tokens"] == 256
    assert done.role == "code_generation" and store.calls[0].role == "code_generation"


def test_chat_call_reads_message_content(fake_server):
    fake_server.default = "chat_ok"
    llm, store = make_llm(fake_server.base_url)
    done = llm.chat([{"role": "user", "content": "hi"}], role="chat_probe", max_tokens=4)
    assert done.text == "hello" and done.usage.completion_tokens == 3
    assert store.calls[0].kind == "chat"


def test_chat_api_sends_completion_prompts_as_messages(fake_server):
    fake_server.default = "chat_ok"
    llm, _ = make_llm(fake_server.base_url, api="chat")
    llm.complete("Question: 1?", role="r", max_tokens=4)
    assert fake_server.bodies[0]["messages"][-1] == {"role": "user", "content": "Question: 1?"}


def test_missing_usage_counts_zero(fake_server):
    fake_server.default = "no_usage"
    llm, _ = make_llm(fake_server.base_url)
    done = llm.complete("p", role="r", max_tokens=4)
    assert done.usage.prompt_tokens == 0 and done.finish_reason == "length"


def test_cache_key_depends_on_model_prompt_and_parameters():
    base = cache_key("m", "completion", "p", {"max_tokens": 5})
    assert base == cache_key("m", "completion", "p", {"max_tokens": 5})
    assert base != cache_key("m2", "completion", "p", {"max_tokens": 5})
    assert base != cache_key("m", "completion", "p2", {"max_tokens": 5})
    assert base != cache_key("m", "completion", "p", {"max_tokens": 6})
    assert base != cache_key("m", "chat", "p", {"max_tokens": 5})


def test_models_lists_served_ids(fake_server):
    fake_server.default = "models"
    client = OpenAICompatClient(fake_server.base_url, timeout_s=2)
    assert client.models() == ["fake-model"]


EXTEND_QUERY = {"original_question": "Q?", "original_answer": "a = 2\nans = a",
                "question": "Q? Then 3 more. How many?"}


def test_run_prefills_the_answer_and_returns_it_in_front_of_the_completion(fake_server):
    llm, _ = make_llm(fake_server.base_url)
    done = llm.run("augment_answer_extend", None, EXTEND_QUERY)
    body = fake_server.bodies[0]
    assert body["prompt"].endswith("Longer problem: Q? Then 3 more. How many?\nProgram:\na = 2\nans = a")
    assert done.text == "a = 2\nans = a" + " 42"


def test_grammar_is_sent_to_llama_cpp_only_with_its_slots_filled(fake_server):
    query = {"original_question": "Q?", "step": "extra = 7\nans = subtotal + extra", "operand": 7}
    llama, _ = make_llm(fake_server.base_url, dialect="llama_cpp")
    llama.run("augment_question_extend", None, query)
    openai, _ = make_llm(fake_server.base_url)
    openai.run("augment_question_extend", None, query)
    with_grammar, plain = fake_server.bodies
    assert '"7"' in with_grammar["grammar"] and "{operand}" not in with_grammar["grammar"]
    assert "root ::=" in with_grammar["grammar"] and "grammar" not in plain


def test_grammar_reaches_llama_cpp_on_the_chat_api_too(fake_server):
    fake_server.default = "chat_ok"
    query = {"original_question": "Q?", "step": "extra = 7\nans = subtotal + extra", "operand": 7}
    llama, _ = make_llm(fake_server.base_url, dialect="llama_cpp", api="chat")
    llama.run("augment_question_extend", None, query)
    assert '"7"' in fake_server.bodies[0]["grammar"] and "messages" in fake_server.bodies[0]
