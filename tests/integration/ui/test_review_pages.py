"""The console with a python pool, over HTTP on loopback: created from the pools form, solved
from the Solve page with a JSON expected answer (a scripted LLM writes the program), and its
review pages answer a bad edit with the check's reason."""

from __future__ import annotations

import httpx
import pytest

from tests.integration.ui.ui_servers import csrf_token


@pytest.fixture
def fake_llm(fake_llm_server, monkeypatch):
    monkeypatch.setenv("EXEMPLAR_LLM_BASE_URL", fake_llm_server.base_url)
    monkeypatch.setenv("EXEMPLAR_LLM_MODEL", "fake-model")
    monkeypatch.setenv("EXEMPLAR_LLM_RETRIES", "0")
    return fake_llm_server


def test_a_python_pool_in_the_console(fake_llm, live_url):
    http = httpx.Client(base_url=live_url, timeout=120)
    http.headers["X-CSRF-Token"] = csrf_token(http)  # as the console's pages send it
    page = http.post("/ui/pools", data={"name": "lists", "domain": "python"})
    assert page.status_code == 303 and page.headers["location"] == "/ui/pools/lists"
    assert http.get("/v1/pools/lists").json()["answer_check"] == "ans"
    r = http.post("/v1/pools/lists/examples", json={"examples": [
        {"question": "Reverse [1, 2, 3].", "answer": "ans = [1, 2, 3][::-1]",
         "expected_output": [3, 2, 1]}]})
    example_id = r.json()["created"][0]["id"]

    fake_llm.reply("ans = sorted([3, 1, 2])")
    page = http.post("/ui/solve", data={"pool": "lists", "strategy": "top_k", "retries": "0",
                                        "expected": "[1, 2, 3]", "question": "Sort [3, 1, 2]."})
    assert page.status_code == 200, page.text
    assert 'id="answer">[1, 2, 3]' in page.text and "correct" in page.text

    bad = http.post(f"/ui/review/pools/lists/examples/{example_id}", data={
        "question": "Reverse [1, 2, 3].", "answer": "ans = [1, 2, 3]", "expected_output": "[3, 2, 1]",
        "metadata": "{}"})
    assert bad.status_code == 422 and "WrongAnswer" in bad.text
    bad_json = http.post(f"/ui/review/pools/lists/examples/{example_id}", data={
        "question": "Reverse [1, 2, 3].", "answer": "ans = [1, 2, 3][::-1]", "metadata": "{oops"})
    assert bad_json.status_code == 422 and "metadata is not JSON" in bad_json.text
    none = http.post("/ui/review/pools/lists/decide", data={"state": "approved"})
    assert none.status_code == 422 and "tick at least one" in none.text
    assert http.get("/ui/review/pools/lists?state=bogus").status_code == 422
    assert http.get("/ui/review/jobs/nope").status_code == 404
