"""POST /v1/solve for math over HTTP on SQLite and PostgreSQL: the LLM is a scripted
OpenAI-compatible server on loopback (its completions are the programs), or, in one test, the
embedded Gemma 3 270M; the programs run in the real sandbox."""

from __future__ import annotations

import json

import httpx
import pytest

from app.config import get_settings

POT_PROMPTS = get_settings().paths.data_dir / "pot" / "gsm8k_prompts.jsonl"
EXAMPLES = [
    {"question": "Tom has 3 boxes of 4 pens. How many pens does he have?",
     "answer": "boxes = 3\npens_per_box = 4\nans = boxes * pens_per_box"},
    {"question": "A cake costs $5. How much do 6 cakes cost?",
     "answer": "price = 5\ncakes = 6\nans = price * cakes"},
    {"question": "Sara had 20 apples and gave away 8. How many are left?",
     "answer": "apples = 20\ngiven = 8\nans = apples - given"},
]
QUESTION = "Ann has 3 bags of 4 marbles and finds 1 more. How many marbles does she have?"
CRASHING = "bags = 3\nper_bag = 4\nans = bags * per_bag / (per_bag - 4)"
CORRECT = "bags = 3\nper_bag = 4\nans = bags * per_bag + 1"


@pytest.fixture
def fake_llm(fake_llm_server, monkeypatch):
    """The scripted server as the app's LLM (set before `client` / `live_url` build the app)."""
    monkeypatch.setenv("EXEMPLAR_LLM_BASE_URL", fake_llm_server.base_url)
    monkeypatch.setenv("EXEMPLAR_LLM_MODEL", "fake-model")
    monkeypatch.setenv("EXEMPLAR_LLM_RETRIES", "0")
    return fake_llm_server


def make_math_sandbox(http, name="m", examples=EXAMPLES, domain="math"):
    r = http.post("/v1/pools", json={"name": name, "domain": domain})
    assert r.status_code == 201, r.text
    r = http.post(f"/v1/pools/{name}/examples", json={"examples": examples})
    assert r.status_code == 201, r.text


def test_a_crashing_program_goes_back_with_its_error_and_the_second_try_answers(fake_llm, live_url):
    http = httpx.Client(base_url=live_url, timeout=120)
    make_math_sandbox(http)
    fake_llm.reply(CRASHING, CORRECT)
    r = http.post("/v1/solve", json={"pool": "m", "question": QUESTION, "strategy": "top_k",
                                     "retries": 2, "expected": 13})
    assert r.status_code == 200, r.text
    body = r.json()
    first, second = body["tries"]
    assert first["code"].rstrip() == CRASHING and first["error"]["type"] == "ZeroDivisionError"
    assert first["failure"].startswith("ZeroDivisionError") and first["correct"] is False
    assert second["code"].rstrip() == CORRECT and second["failure"] is None
    assert body["ok"] and body["ans"] == 13 and body["correct"] is True and body["code"] == second["code"]
    assert body["model"] == "fake-model" and body["strategy"] == "top_k"

    # what the LLM was sent: the pool's prompt, then the failed program, its error, a fresh start
    first_sent, second_sent = (b["prompt"] for b in fake_llm.bodies[-2:])
    assert first_sent == body["prompt"] and body["prompt"].endswith(f"Question: {QUESTION}\n# Python code, return ans\n")
    assert second_sent == body["prompt"] + second["prompt_added"]
    assert second["prompt_added"].startswith(CRASHING + "\n# Error: ZeroDivisionError")
    assert second["prompt_added"].endswith("# Fixed Python code, return ans\n")
    assert fake_llm.bodies[-2]["stop"] == ["\n\n", "\nQuestion:"]
    # a retry also stops at the error comment: the model must not write errors of its own
    assert fake_llm.bodies[-1]["stop"] == ["\n\n", "\nQuestion:", "\n# Error:"]
    assert {e["question"] for e in body["examples"]} <= {e["question"] for e in EXAMPLES}
    assert all(f"Question: {e['question']}" in body["prompt"] for e in body["examples"])

    # accounting: the server's token counts, one LLM call per try, none for top_k's features
    steps = body["steps"]
    assert [(s["step"], s["attempt"]) for s in steps] == [
        ("features", 0), ("generation", 1), ("execution", 1), ("retry", 2), ("execution", 2)]
    assert steps[0]["llm_calls"] == 0 and steps[0]["prompt_tokens"] == 0
    assert body["prompt_tokens"] == len(first_sent.split()) == steps[1]["prompt_tokens"]
    assert steps[3]["prompt_tokens"] == len(second_sent.split())
    assert [s["llm_calls"] for s in steps if s["step"] in ("generation", "retry")] == [1, 1]
    assert body["totals"]["llm_calls"] == 2
    assert body["totals"]["completion_tokens"] == len(CRASHING.split()) + len(CORRECT.split())


def test_without_retries_the_crash_is_the_answer_and_a_missing_ans_is_a_failure(fake_llm, client):
    make_math_sandbox(client)
    fake_llm.reply(CRASHING)
    body = client.post("/v1/solve", json={"pool": "m", "question": QUESTION, "strategy": "fixed"}).json()
    assert len(body["tries"]) == 1 and not body["ok"] and body["error"]["type"] == "ZeroDivisionError"
    assert len(body["examples"]) == 3 and [e["position"] for e in body["examples"]] == [0, 1, 2]
    assert [e["question"] for e in body["examples"]] == [e["question"] for e in EXAMPLES]  # pool order
    fake_llm.reply("total = 13", "ans = 13")
    body = client.post("/v1/solve", json={"pool": "m", "question": QUESTION + " ", "strategy": "all",
                                          "retries": 1}).json()
    assert [t["failure"] for t in body["tries"]] == ["the program finished without setting `ans`", None]
    assert body["ans"] == 13 and body["correct"] is None


def test_errors_are_4xx_and_5xx_with_detail_and_field(fake_llm, client, monkeypatch):
    r = client.post("/v1/solve", json={"pool": "nope", "question": QUESTION})
    assert r.status_code == 404 and r.json()["field"] == "pool"
    make_math_sandbox(client)
    r = client.post("/v1/solve", json={"pool": "m", "question": QUESTION, "strategy": "best"})
    assert r.status_code == 422 and "strategy" in r.json()["detail"]
    r = client.post("/v1/solve", json={"pool": "m", "question": QUESTION, "select": {"epsilon": -1}})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "select.epsilon"
    r = client.post("/v1/solve", json={"pool": "m", "question": QUESTION, "retries": 4})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "retries"
    r = client.post("/v1/solve", json={"pool": "m"})
    assert r.status_code == 422 and r.json()["field"] == "question"
    r = client.post("/v1/solve", json={"pool": "m", "question": QUESTION, "task": {"template": "pick_place"}})
    assert r.status_code == 422 and r.json()["field"] == "task"
    make_math_sandbox(client, "robot", [{"question": "objects = ['red block', 'blue bowl']\n# put the red block "
                                 "in the blue bowl.", "answer": "put_first_on_second('red block', 'blue bowl')"}],
              domain="tabletop")
    r = client.post("/v1/solve", json={"pool": "robot", "question": "stack the blocks"})
    assert r.status_code == 422 and r.json()["field"] == "task"
    r = client.post("/v1/solve", json={"pool": "robot", "task": {"template": "no_such_template"}})
    assert r.status_code == 422 and r.json()["field"] == "task"

    fake_llm.default = "500"
    r = client.post("/v1/solve", json={"pool": "m", "question": QUESTION, "strategy": "fixed"})
    assert r.status_code == 503, r.text
    assert set(r.json()) == {"detail", "field"} and fake_llm.base_url.split("/v1")[0] in r.json()["detail"]


@pytest.mark.llm
def test_the_embedded_llm_solves_through_the_whole_path(embedded_llm_env, client):
    if not POT_PROMPTS.exists():
        pytest.skip(f"{POT_PROMPTS} not found")
    seeds = [json.loads(line) for line in POT_PROMPTS.read_text().splitlines() if line.strip()]
    make_math_sandbox(client, "pot", [{"question": s["question"], "answer": s["answer"]} for s in seeds])
    question = "A baker makes 12 loaves a day and sells them for $3 each. How many dollars does he make in 5 days?"
    r = client.post("/v1/solve", json={"pool": "pot", "question": question, "strategy": "scheme1",
                                       "retries": 1, "expected": 180})
    assert r.status_code == 200, r.text
    body = r.json()
    features, generation = body["steps"][0], body["steps"][1]
    # Scheme 1 with the default weights asks the LLM for the concepts and the rough answer
    assert features["step"] == "features" and features["llm_calls"] == 2 and features["prompt_tokens"] > 0
    assert generation["llm_calls"] == 1 and generation["prompt_tokens"] == body["prompt_tokens"] > 100
    assert body["model"] and 1 <= len(body["examples"]) <= 9 and body["code"]
    # the verdict follows from the last try, whatever the small model wrote
    assert body["ok"] == (body["tries"][-1]["failure"] is None)
    assert len(body["tries"]) == (1 if body["tries"][0]["failure"] is None else 2)
    assert body["correct"] is (body["tries"][-1]["correct"]) and (body["ok"] or not body["correct"])
