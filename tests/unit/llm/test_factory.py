"""Building the LLM from settings, and the app's lazy provider (no model: a fake endpoint)."""

from __future__ import annotations

import pytest

from app.config import Settings
from app.llm import LLMProvider, build_llm, open_llm


def settings_for(url: str, **extra) -> Settings:
    return Settings(llm_base_url=url, llm_timeout_s=3.0, llm_retries=0, **extra)


def test_endpoint_settings_reach_the_requests(fake_server):
    s = settings_for(fake_server.base_url, llm_model="my-model", llm_api_key="sk-test",
                     llm_dialect="vllm", llm_extra_body={"top_k": 1})  # fmt: skip
    with open_llm(s) as llm:
        llm.complete("p", role="r", max_tokens=3, repeat_penalty=1.0)
    body = fake_server.bodies[0]
    assert (body["model"], body["top_k"], body["repetition_penalty"]) == ("my-model", 1, 1.0)


def test_extra_body_comes_from_a_json_environment_variable(monkeypatch, fake_server):
    monkeypatch.setenv("EXEMPLAR_LLM_EXTRA_BODY", '{"min_p": 0.1}')
    with open_llm(settings_for(fake_server.base_url)) as llm:
        assert llm.extra_body == {"min_p": 0.1}


def test_empty_model_asks_the_endpoint_which_it_serves(fake_server):
    fake_server.script.append("models")
    with open_llm(settings_for(fake_server.base_url, llm_model="")) as llm:
        assert llm.model == "fake-model"


def test_chat_api_setting(fake_server):
    fake_server.default = "chat_ok"
    with open_llm(settings_for(fake_server.base_url, llm_api="chat")) as llm:
        assert llm.complete("p", role="r", max_tokens=3).text == "hello"


def test_provider_builds_once_on_first_use_and_closes(fake_server):
    provider = LLMProvider(settings_for(fake_server.base_url))
    assert not provider.started and provider.readiness() == {
        "ok": True, "started": False, "endpoint": fake_server.base_url}
    first = provider.get()
    assert provider.get() is first and provider.started
    provider.close()
    assert not provider.started


def test_provider_start_failure_is_reported_not_raised(tmp_path):
    pytest.importorskip("llama_cpp")
    bad = tmp_path / "bad.gguf"
    bad.write_bytes(b"nope")
    provider = LLMProvider(Settings(llm_base_url=None, llm_embedded_model_path=str(bad)))
    assert provider.start() is False
    assert provider.readiness()["ok"] is False


def test_build_llm_defaults_to_an_in_memory_store(fake_server):
    llm = build_llm(settings_for(fake_server.base_url))
    try:
        llm.complete("p", role="r", max_tokens=3)
        assert llm.usage().total.calls == 1
    finally:
        llm.close()
