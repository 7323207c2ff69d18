"""The client against a local server that fails on purpose: every failure is typed and bounded."""

from __future__ import annotations

import pytest

from app.llm import (
    LLM,
    LLMBadResponse,
    LLMError,
    LLMRateLimited,
    LLMRequestRejected,
    LLMTimeout,
    LLMUnavailable,
    MemoryLLMStore,
    OpenAICompatClient,
)
from app.llm.embedded import free_loopback_port

TIMEOUT_S = 1.5
# Bound for "within the timeout": the budget plus scheduling slack, never a multiple of it.
BOUND_S = TIMEOUT_S + 2.0


def make_llm(url: str, *, retries: int = 2, timeout_s: float = TIMEOUT_S, store=None) -> LLM:
    client = OpenAICompatClient(url, timeout_s=timeout_s, retries=retries, backoff_s=0.05, max_concurrency=2)
    return LLM(client, model="fake-model", store=store if store is not None else MemoryLLMStore())


def test_500_then_garbage_then_silence_each_raise_typed_error_within_timeout(fake_server, stopwatch):
    fake_server.default = "500"
    llm = make_llm(fake_server.base_url)
    with stopwatch() as w, pytest.raises(LLMUnavailable, match="500"):
        llm.complete("p", role="test", max_tokens=4)
    assert w.elapsed < BOUND_S
    fake_server.default = "garbage"
    with stopwatch() as w, pytest.raises(LLMBadResponse, match="not JSON"):
        llm.complete("p", role="test", max_tokens=4)
    assert w.elapsed < BOUND_S
    fake_server.default = "silent"
    with stopwatch() as w, pytest.raises(LLMTimeout):
        llm.complete("p", role="test", max_tokens=4)
    assert w.elapsed < BOUND_S
    # and the same instance still works once the server behaves
    fake_server.default = "ok"
    done = llm.complete("p", role="test", max_tokens=4, stop=["\n\n"])
    assert done.text == " 42"
    assert llm.counters.errors == 3


def test_5xx_is_retried_then_succeeds(fake_server):
    fake_server.script.extend(["500", "500"])
    llm = make_llm(fake_server.base_url, retries=2)
    assert llm.complete("p", role="test", max_tokens=4).text.startswith(" 42")
    assert fake_server.connections == 3


def test_retries_are_bounded_and_counted(fake_server):
    fake_server.default = "500"
    llm = make_llm(fake_server.base_url, retries=2)
    with pytest.raises(LLMUnavailable) as err:
        llm.complete("p", role="test", max_tokens=4)
    assert err.value.attempts == 3
    assert fake_server.connections == 3


def test_429_exhausted_is_rate_limited(fake_server):
    fake_server.default = "429"
    with pytest.raises(LLMRateLimited):
        make_llm(fake_server.base_url, retries=1).complete("p", role="test", max_tokens=4)


def test_4xx_is_rejected_without_retry(fake_server):
    fake_server.default = "400"
    with pytest.raises(LLMRequestRejected) as err:
        make_llm(fake_server.base_url).complete("p", role="test", max_tokens=4)
    assert err.value.upstream_status == 400
    assert fake_server.connections == 1


@pytest.mark.parametrize("behaviour", ["json_list", "no_choices", "bytes"])
def test_malformed_answers_are_bad_response(fake_server, behaviour):
    fake_server.default = behaviour
    with pytest.raises(LLMBadResponse):
        make_llm(fake_server.base_url, retries=0).complete("p", role="test", max_tokens=4)


def test_server_hanging_up_is_unavailable(fake_server):
    fake_server.default = "close"
    with pytest.raises(LLMUnavailable):
        make_llm(fake_server.base_url, retries=1).complete("p", role="test", max_tokens=4)


def test_trickling_answer_is_cut_off_at_the_deadline(fake_server, stopwatch):
    fake_server.default = "trickle"
    with stopwatch() as w, pytest.raises(LLMTimeout):
        make_llm(fake_server.base_url).complete("p", role="test", max_tokens=4)
    assert w.elapsed < BOUND_S


def test_nothing_listening_is_unavailable_quickly(stopwatch):
    url = f"http://127.0.0.1:{free_loopback_port()}/v1"
    with stopwatch() as w, pytest.raises(LLMUnavailable, match="cannot connect"):
        make_llm(url).complete("p", role="test", max_tokens=4)
    assert w.elapsed < BOUND_S


def test_failed_calls_are_recorded_with_their_role(fake_server):
    fake_server.default = "garbage"
    store = MemoryLLMStore()
    llm = make_llm(fake_server.base_url, store=store)
    with pytest.raises(LLMError):
        llm.complete("p", role="concept_extraction", max_tokens=4)
    (call,) = store.calls
    assert (call.role, call.ok, call.error.split(":")[0]) == ("concept_extraction", False, "LLMBadResponse")


def test_errors_carry_an_http_status_for_the_api():
    assert (LLMUnavailable("x").http_status, LLMTimeout("x").http_status, LLMBadResponse("x").http_status) == (
        503,
        504,
        502,
    )
