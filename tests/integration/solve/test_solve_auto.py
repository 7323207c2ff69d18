"""`strategy: "auto"` and self-consistency through POST /v1/solve and /v1/select over HTTP: a
uvicorn server on loopback, a real SQLite database, the real sandbox, the scripted LLM server.
The pool's auto choice is stored the way `exemplar calibrate` stores it (from a calibration's
paired results)."""

from __future__ import annotations

import httpx
import pytest

from tests.integration.solve.test_solve_api import CORRECT, CRASHING, EXAMPLES, QUESTION, make_math_sandbox

MORE = EXAMPLES + [
    {"question": "A box holds 6 eggs. How many eggs are in 4 boxes?", "answer": "ans = 6 * 4"},
    {"question": "Ben reads 5 pages a day. How many pages in 7 days?", "answer": "ans = 5 * 7"},
]


@pytest.fixture
def fake_llm(fake_llm_server, monkeypatch):
    monkeypatch.setenv("EXEMPLAR_LLM_BASE_URL", fake_llm_server.base_url)
    monkeypatch.setenv("EXEMPLAR_LLM_MODEL", "fake-model")
    monkeypatch.setenv("EXEMPLAR_LLM_RETRIES", "0")
    return fake_llm_server


def calibrate_top_k_2(services, pool: str) -> dict:
    """A calibration whose cheapest setting not worse than fixed is top_k with 2 examples."""
    from app.evaluation.calibrate import Outcome, Setting, choose_setting, store_auto_choice

    right = tuple(i < 30 for i in range(100))
    grid = [Setting("fixed", "fixed", {}), Setting("top_k k=2", "top_k", {"max_examples": 2}),
            Setting("top_k k=1", "top_k", {"max_examples": 1})]
    outcomes = {"fixed": Outcome(right, tokens=500), "top_k k=2": Outcome(right, tokens=250),
                "top_k k=1": Outcome(tuple(i < 10 for i in range(100)), tokens=120)}
    choice = choose_setting(outcomes)
    picked = next(s for s in grid if s.name == choice["chosen"])
    choice = {**choice, "strategy": picked.strategy, "overrides": picked.overrides}
    store_auto_choice(services.sessions, pool, choice, "100 constructed dev questions")
    return choice


def test_auto_uses_the_calibrated_choice_and_reports_it(fake_llm, live_url, services):
    http = httpx.Client(base_url=live_url, timeout=120)
    make_math_sandbox(http, "m", MORE)
    # not calibrated: no strategy is Scheme 1 (as before), auto is the fixed prompt, said so
    fake_llm.reply(CORRECT)
    body = http.post("/v1/solve", json={"pool": "m", "question": QUESTION, "strategy": "auto"}).json()
    assert body["strategy"] == "auto" and body["strategy_used"] == "fixed"
    assert "no accuracy calibration" in body["why"] and len(body["examples"]) == len(MORE)
    sel = http.post("/v1/select", json={"pool": "m", "question": QUESTION}).json()
    assert sel["strategy"] == sel["strategy_used"] == "scheme1" and sel["why"] is None

    choice = calibrate_top_k_2(services, "m")
    assert choice["chosen"] == "top_k k=2"

    # calibrated: auto is the default, and the response says what ran and why
    fake_llm.reply(CRASHING, CORRECT)
    r = http.post("/v1/solve", json={"pool": "m", "question": QUESTION, "retries": 1, "expected": 13})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["strategy"] == "auto" and body["strategy_used"] == "top_k"
    assert body["why"] == choice["why"] and "top_k k=2" in body["why"] and "McNemar" in body["why"]
    assert len(body["examples"]) == 2 and body["correct"] is True and len(body["tries"]) == 2
    sent = fake_llm.bodies[-2]["prompt"]
    assert sent == body["prompt"] and sum(f"Question: {e['question']}" in sent for e in MORE) == 2

    sel = http.post("/v1/select", json={"pool": "m", "question": QUESTION, "strategy": "auto"}).json()
    assert sel["strategy_used"] == "top_k" and sel["params"]["max_examples"] == 2
    assert [e["id"] for e in sel["examples"]] == [e["id"] for e in body["examples"]]
    # request knobs still override the calibrated ones; a named strategy is used as named
    sel = http.post("/v1/select", json={"pool": "m", "question": QUESTION, "max_examples": 3}).json()
    assert sel["strategy_used"] == "top_k" and len(sel["examples"]) == 3
    fixed = http.post("/v1/select", json={"pool": "m", "question": QUESTION, "strategy": "fixed"}).json()
    assert fixed["strategy"] == fixed["strategy_used"] == "fixed" and fixed["why"] is None
    assert len(fixed["examples"]) == len(MORE)
    stored = http.get("/v1/pools/m").json()
    assert stored["selection_params"]["auto"]["setting"] == "top_k k=2"


def test_self_consistency_votes_over_the_samples_that_ran_with_retries(fake_llm, live_url):
    http = httpx.Client(base_url=live_url, timeout=120)
    make_math_sandbox(http, "m", MORE)
    # sample 1: crashes, its retry answers 12; sample 2: 13; sample 3: crashes twice (no vote).
    # 12 and 13 tie with one vote each: the first (sample 1's 12) wins.
    fake_llm.reply(CRASHING, "ans = 12", "ans = 13", CRASHING, CRASHING)
    r = http.post("/v1/solve", json={"pool": "m", "question": QUESTION, "strategy": "fixed",
                                     "samples": 3, "retries": 1, "expected": 13})
    assert r.status_code == 200, r.text
    body = r.json()
    assert [(t["sample"], t["attempt"]) for t in body["tries"]] == [(1, 1), (1, 2), (2, 1), (3, 1), (3, 2)]
    vote = body["vote"]
    assert vote["samples"] == 3 and vote["voted"] == 2 and vote["chosen_sample"] == 1
    assert [(g["ans"], g["samples"]) for g in vote["groups"]] == [(12, [1]), (13, [2])]
    assert body["ans"] == 12 and body["correct"] is False and body["ok"] is True
    assert body["code"].rstrip() == "ans = 12"
    sent = fake_llm.bodies[-5:]
    assert [b["temperature"] for b in sent] == [0.4] * 5 and [b["seed"] for b in sent] == [0, 0, 1, 2, 2]
    assert body["totals"]["llm_calls"] == 5

    # a majority beats the first answer; a crashed sample never votes
    fake_llm.reply("ans = 12", CRASHING, "ans = 13", "ans = 13")
    body = http.post("/v1/solve", json={"pool": "m", "question": QUESTION + " ", "strategy": "fixed",
                                        "samples": 4, "seed": 7, "expected": 13}).json()
    assert body["ans"] == 13 and body["correct"] is True and body["vote"]["chosen_sample"] == 3
    assert [b["seed"] for b in fake_llm.bodies[-4:]] == [7, 8, 9, 10]

    r = http.post("/v1/solve", json={"pool": "m", "question": QUESTION, "samples": 2, "temperature": 0})
    assert r.status_code == 422 and "temperature" in r.text
    r = http.post("/v1/solve", json={"pool": "m", "question": QUESTION, "samples": 11})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "samples"
    make_math_sandbox(http, "robot", [{"question": "objects = ['red block', 'blue bowl']\n# put the red block "
                               "in the blue bowl.", "answer": "put_first_on_second('red block', 'blue bowl')"}],
              domain="tabletop")
    r = http.post("/v1/solve", json={"pool": "robot", "task": {"template": "pick_place"}, "samples": 3})
    assert r.status_code == 422 and r.json()["field"] == "samples" and "retries" in r.json()["detail"]


def test_a_calibration_run_through_the_solve_service_chooses_and_auto_uses_it(fake_llm, live_url,
                                                                              services, tmp_path):
    """The whole path: `run_accuracy_calibration` answers 10 dev questions with fixed and with
    top_k k=1 (the scripted LLM answers every prompt right), finds top_k k=1 not worse and
    cheaper, stores it; /v1/solve then uses it by default."""
    from app.evaluation.calibrate import Setting, run_accuracy_calibration
    from app.evaluation.data import MathQuestion
    from app.evaluation.solvers import MeteredLLM

    http = httpx.Client(base_url=live_url, timeout=120)
    make_math_sandbox(http, "m", MORE)
    dev = [MathQuestion(i, f"Ann has {i} bags and finds 13 marbles. How many marbles did she find?", 13.0)
           for i in range(10)]
    fake_llm.reply(*["ans = 13"] * 20)
    grid = [Setting("fixed", "fixed", {}), Setting("top_k k=1", "top_k", {"max_examples": 1})]
    choice = run_accuracy_calibration(services, MeteredLLM(services.llm.get()), "m", dev,
                                      out=tmp_path / "cal", source="10 constructed questions",
                                      commit="test", model="fake-model", weights={}, settings=grid)
    assert choice["chosen"] == "top_k k=1" and choice["test_has_power"]
    assert choice["settings"]["top_k k=1"]["correct"] == choice["settings"]["fixed"]["correct"] == 10
    assert choice["settings"]["top_k k=1"]["tokens_ratio"] < 1
    md = (tmp_path / "cal" / "report.md").read_text()
    assert md.startswith("**auto for pool `m` with fake-model: `top_k k=1`.**") and "McNemar" in md
    assert len((tmp_path / "cal" / "results.jsonl").read_text().splitlines()) == 20

    fake_llm.reply(CORRECT)
    body = http.post("/v1/solve", json={"pool": "m", "question": QUESTION, "expected": 13}).json()
    assert body["strategy"] == "auto" and body["strategy_used"] == "top_k"
    assert len(body["examples"]) == 1 and body["why"] == choice["why"] and body["correct"] is True
