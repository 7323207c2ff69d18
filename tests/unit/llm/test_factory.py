"""Building the LLM from settings through the provider (no model: a fake endpoint)."""

from __future__ import annotations

import pytest

from app.config import LLMSettings
from app.llm import LLMProvider


def settings_for(url: str, **extra) -> LLMSettings:
    return LLMSettings(base_url=url, timeout_s=3.0, retries=0, **extra)


def test_endpoint_settings_reach_the_requests(fake_server):
    s = settings_for(fake_server.base_url, model="my-model", api_key="sk-test", dialect="vllm",
                     extra_body={"top_k": 1})
    with LLMProvider(s) as provider:
        provider.get().complete("p", role="r", max_tokens=3, repeat_penalty=1.0)
    body = fake_server.bodies[0]
    assert (body["model"], body["top_k"], body["repetition_penalty"]) == ("my-model", 1, 1.0)


def test_extra_body_comes_from_a_json_environment_variable(monkeypatch, fake_server):
    monkeypatch.setenv("EXEMPLAR_LLM_EXTRA_BODY", '{"min_p": 0.1}')
    with LLMProvider(settings_for(fake_server.base_url)) as provider:
        assert provider.get().extra_body == {"min_p": 0.1}


def test_empty_model_asks_the_endpoint_which_it_serves(fake_server):
    fake_server.script.append("models")
    with LLMProvider(settings_for(fake_server.base_url, model="")) as provider:
        assert provider.get().model == "fake-model"


def test_chat_api_setting(fake_server):
    fake_server.default = "chat_ok"
    with LLMProvider(settings_for(fake_server.base_url, api="chat")) as provider:
        assert provider.get().complete("p", role="r", max_tokens=3).text == "hello"


def test_provider_builds_once_on_first_use_and_closes(fake_server):
    provider = LLMProvider(settings_for(fake_server.base_url))
    assert not provider.started and provider.readiness() == {
        "ok": True, "started": False, "endpoint": fake_server.base_url}
    first = provider.get()
    assert provider.get() is first and provider.started
    assert provider.endpoint == fake_server.base_url
    provider.close()
    assert not provider.started


def test_provider_start_failure_is_reported_not_raised(tmp_path):
    pytest.importorskip("llama_cpp")
    bad = tmp_path / "bad.gguf"
    bad.write_bytes(b"nope")
    provider = LLMProvider(LLMSettings(base_url=None, embedded_model_path=str(bad)))
    assert provider.start() is False
    assert provider.readiness()["ok"] is False


def test_the_provider_defaults_to_an_in_memory_store(fake_server):
    with LLMProvider(settings_for(fake_server.base_url)) as provider:
        llm = provider.get()
        llm.complete("p", role="r", max_tokens=3)
        assert llm.usage().total.calls == 1


def test_an_llm_given_to_the_provider_is_its_owners_to_close(fake_server):
    with LLMProvider(settings_for(fake_server.base_url)) as built:
        llm = built.get()
        provider = LLMProvider.of(llm)
        assert provider.get() is llm and provider.endpoint == fake_server.base_url
        fake_server.script.append("models")
        assert provider.readiness()["served"] == ["fake-model"]
        provider.close()
        assert llm.complete("p", role="r", max_tokens=3).text  # still open
