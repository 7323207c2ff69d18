"""Pytest plugin: one embedded LLM for the whole test run (loaded from tests/conftest.py by
`pytest_plugins = ["tests.llm_fixtures"]`).

Fixtures:
    embedded_llm_server  session: the llama-cpp-python server with Gemma 3 270M on 127.0.0.1,
                         started once on first use and stopped at the end of the run. With
                         EXEMPLAR_TEST_LLM_BASE_URL set, that endpoint is used instead.
    llm                  a fresh `LLM` on that server (in-memory cache and accounting, so each
                         test sees its own counts).
    embedded_llm_env     sets EXEMPLAR_LLM_BASE_URL / _MODEL / _DIALECT to the shared server for
                         one test, so an app or worker built from settings uses it instead of
                         starting a model of its own.

Importing this plugin sets EXEMPLAR_LLM_START=lazy (unless already set): an app created in a
test starts no LLM until a request needs one.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import pytest

from app.llm import LLM, EmbeddedServer, MemoryLLMStore, OpenAICompatClient

os.environ.setdefault("EXEMPLAR_LLM_START", "lazy")


@dataclass(frozen=True)
class LLMEndpoint:
    base_url: str
    model: str
    dialect: str


@pytest.fixture(scope="session")
def embedded_llm_server():
    external = os.environ.get("EXEMPLAR_TEST_LLM_BASE_URL")
    if external:
        yield LLMEndpoint(external, os.environ.get("EXEMPLAR_TEST_LLM_MODEL", ""), "openai")
        return
    try:
        import llama_cpp  # noqa: F401
    except ImportError:
        pytest.skip("llama-cpp-python[server] is not installed: no embedded LLM")
    server = EmbeddedServer(startup_timeout_s=180)
    server.start()
    try:
        yield LLMEndpoint(server.base_url, server.model, "llama_cpp")
    finally:
        server.stop()


@pytest.fixture
def llm(embedded_llm_server):
    client = OpenAICompatClient(embedded_llm_server.base_url, timeout_s=120, max_concurrency=1, retries=1)
    instance = LLM(client, model=embedded_llm_server.model, store=MemoryLLMStore(),
                   dialect=embedded_llm_server.dialect)  # fmt: skip
    yield instance
    instance.close()


@pytest.fixture
def embedded_llm_env(embedded_llm_server, monkeypatch):
    monkeypatch.setenv("EXEMPLAR_LLM_BASE_URL", embedded_llm_server.base_url)
    monkeypatch.setenv("EXEMPLAR_LLM_MODEL", embedded_llm_server.model)
    monkeypatch.setenv("EXEMPLAR_LLM_DIALECT", embedded_llm_server.dialect)
    try:
        from app.config import get_settings

        get_settings.cache_clear()
        yield embedded_llm_server
        get_settings.cache_clear()
    except ImportError:
        yield embedded_llm_server
