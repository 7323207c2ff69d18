"""The app with its LLM: stats route, readiness, and staying up when the LLM is broken."""

from __future__ import annotations

import pytest
from fastapi.testclient import TestClient

from app.api.deps import get_llm
from app.llm import LLMError
from app.llm.sql_store import SqlLLMStore
from app.llm.store import CallRecord


def make_client(settings, **llm):
    from app.main import create_app

    return TestClient(create_app(settings.override(llm=llm)))


def test_stats_start_empty_and_sum_recorded_calls(settings, embedder):
    with make_client(settings, start="lazy") as client:
        body = client.get("/v1/llm/stats").json()
        assert body["started"] is False and body["total"]["calls"] == 0 and body["cache"]["entries"] == 0
        store = SqlLLMStore(client.app.state.services.sessions)
        store.record(CallRecord("code_generation", "m", "completion", 120, 30, 900.0, False, "k", tag="run-a"))
        store.record(CallRecord("code_generation", "m", "completion", 0, 0, 2.0, True, "k", tag="run-a"))
        store.record(CallRecord("concept_extraction", "m", "completion", 40, 5, 100.0, False, None, tag="run-b"))
        body = client.get("/v1/llm/stats").json()
        assert body["total"]["prompt_tokens"] == 160 and body["total"]["cache_hits"] == 1
        run_a = client.get("/v1/llm/stats", params={"tag": "run-a"}).json()
        assert [r["role"] for r in run_a["roles"]] == ["code_generation"]
        assert run_a["roles"][0]["calls"] == 2


def test_service_stays_up_when_the_llm_endpoint_fails(settings, embedder, fake_llm_server):
    fake_llm_server.default = "500"
    with make_client(settings, base_url=fake_llm_server.base_url, model="fake-model",
                     start="eager", timeout_s=2.0, retries=1, backoff_s=0.05) as client:
        llm = client.app.state.services.llm.get()
        with pytest.raises(LLMError):
            llm.complete("p", role="code_generation", max_tokens=4)
        assert client.get("/healthz").status_code == 200
        ready = client.get("/readyz").json()
        assert ready["checks"]["llm"]["ok"] is False
        stats = client.get("/v1/llm/stats").json()
        assert stats["started"] is True and stats["total"]["errors"] == 1
        fake_llm_server.default = "ok"
        assert llm.complete("p", role="code_generation", max_tokens=4).text.startswith(" 42")


def test_embedded_model_that_cannot_start_leaves_the_service_up(settings, embedder, tmp_path):
    pytest.importorskip("llama_cpp")
    broken = tmp_path / "not-a-model.gguf"
    broken.write_bytes(b"not a gguf file")
    with make_client(settings, base_url=None, start="eager", embedded_model_path=str(broken),
                     embedded_startup_timeout_s=60.0) as client:
        assert client.get("/healthz").status_code == 200
        llm_check = client.get("/readyz").json()["checks"]["llm"]
        assert llm_check["ok"] is False and "exited" in llm_check["error"]


def test_llm_errors_answer_json_with_their_status(settings, embedder):
    from fastapi import Depends

    from app.main import create_app

    app = create_app(settings.override(llm={"base_url": "http://127.0.0.1:9/v1", "start": "lazy",
                                            "timeout_s": 1.0, "retries": 0}))

    @app.get("/test-only/llm")
    def call_llm(llm=Depends(get_llm)):
        return {"text": llm.complete("p", role="probe", max_tokens=2).text}

    with TestClient(app) as client:
        response = client.get("/test-only/llm")
    assert response.status_code == 503
    assert "cannot connect" in response.json()["detail"]
