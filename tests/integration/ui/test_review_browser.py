"""The review loop in a real headless browser against the service on loopback: an augment job's
candidates (rejected ones grouped by reason with counts) approved and rejected from its page, a
python pool's pending example edited (a wrong answer refused with its reason, then fixed), its
history read, and the pool's approval option switched; the API then selects accordingly."""

from __future__ import annotations

import httpx
import pytest
from selenium.webdriver.common.by import By

from app.augmentation.schemas import AugmentResult
from app.jobs.queue import JobQueue
from app.store.db import make_engine
from tests.conftest import _truncate
from tests.integration.api.serving import serve
from tests.integration.ui.browser import require_browser, start_browser, wait_for
from tests.integration.ui.ui_servers import offline_env

pytestmark = [pytest.mark.browser]

SEEDS = [{"question": "Reverse the list [1, 2, 3].", "answer": "ans = [1, 2, 3][::-1]",
          "expected_output": [3, 2, 1]},
         {"question": "Sort [3, 1, 2].", "answer": "ans = sorted([3, 1, 2])",
          "expected_output": [1, 2, 3]}]


@pytest.fixture(scope="module")
def server(db_url):
    require_browser()
    _truncate(db_url)
    with serve(db_url, env=offline_env(db_url)) as s:
        s.db_url = db_url
        yield s


@pytest.fixture
def browser(tmp_path):
    driver = start_browser(tmp_path / "profile")
    yield driver
    driver.quit()


def _augmented(http, seed_ids):
    r = http.post("/v1/pools/lists/examples", json={"examples": [
        {"question": "Give [1, 2, 3] in reverse order.", "answer": "ans = list(reversed([1, 2, 3]))",
         "expected_output": [3, 2, 1], "origin": "augmented", "parent_id": seed_ids[0],
         "stage": 1, "iteration": 0},
        {"question": "Put [3, 1, 2] in order.", "answer": "xs = [3, 1, 2]\nxs.sort()\nans = xs",
         "expected_output": [1, 2, 3], "origin": "augmented", "parent_id": seed_ids[1],
         "stage": 1, "iteration": 0},
        {"question": "Reverse [4, 5].", "answer": "ans = [4, 5][::-1]", "expected_output": [5, 4],
         "origin": "augmented", "parent_id": seed_ids[0], "stage": 1, "iteration": 0}]})
    assert r.status_code == 201, r.text
    return [e["id"] for e in r.json()["created"]]


def _finished_augment_job(db_url, accepted):
    engine = make_engine(db_url)
    queue = JobQueue(engine)
    try:
        job_id = queue.enqueue("augment", {"pool": "lists"})
        lease = queue.claim("test-worker", lease_s=60, kinds=["augment"])
        rejected = [{"seed_id": a["parent_id"], "stage": 1, "iteration": 0, "attempt": n,
                     "reason": reason, "detail": detail, "question": "Flip it.",
                     "answer": "ans = 0"}
                    for n, (reason, detail) in enumerate([
                        ("output_mismatch", "0 != [3, 2, 1]"), ("output_mismatch", "0 != [1, 2, 3]"),
                        ("candidate_failed", "NameError: xs")], start=1) for a in accepted[:1]]
        result = AugmentResult.model_validate({
            "pool": "lists", "domain": "python", "stages": [1], "iterations": 1, "retries": 2,
            "counts": {"seeds": 2, "accepted": len(accepted), "created": len(accepted),
                       "already_stored": 0, "rejected": len(rejected), "skipped": 0,
                       "attempts": 6, "llm_calls": 12},
            "yield": 0.5, "llm_calls_per_accepted": 4.0, "accepted": accepted,
            "rejected": rejected, "skipped": []})
        assert queue.complete(lease, result.as_json(), progress={"examples_done": 2})
        return job_id
    finally:
        engine.dispose()


def _state(d, example_id):
    return d.find_element(By.CSS_SELECTOR, f"#row-{example_id} [data-state]").get_attribute(
        "data-state")


def test_review_an_augment_job_and_a_pool_in_the_console(server, browser):
    base, d = server.base_url, browser
    http = httpx.Client(base_url=base, timeout=120)
    r = http.post("/v1/pools", json={"name": "lists", "domain": "python",
                                     "require_approval": True})
    assert r.status_code == 201, r.text
    seed_ids = [e["id"] for e in http.post("/v1/pools/lists/examples",
                                           json={"examples": SEEDS}).json()["created"]]
    aug = _augmented(http, seed_ids)
    stored = {e["id"]: e for e in http.get("/v1/pools/lists/examples").json()["items"]}
    accepted = [{"id": i, "parent_id": stored[i]["parent_id"], "seed_id": stored[i]["parent_id"],
                 "stage": 1, "iteration": 0, "question": stored[i]["question"], "passage": None,
                 "answer": stored[i]["answer"], "expected_output": stored[i]["expected_output"],
                 "stored": "created"} for i in aug]
    job_id = _finished_augment_job(server.db_url, accepted)

    # the job page links to its review; rejected tries are grouped by reason with counts
    d.get(f"{base}/ui/jobs/{job_id}")
    d.find_element(By.ID, "review-link").click()
    wait_for(d, lambda d: d.find_element(By.ID, "rejected-groups"), what="the review page")
    groups = {g.get_attribute("data-reason"): g.find_element(By.CSS_SELECTOR, ".count").text
              for g in d.find_elements(By.CSS_SELECTOR, "#rejected-groups .group")}
    assert groups == {"output_mismatch": "2", "candidate_failed": "1"}
    assert [_state(d, i) for i in aug] == ["pending"] * 3

    d.find_element(By.ID, f"pick-{aug[0]}").click()
    d.find_element(By.ID, "decide-reason").send_keys("same list, clearer wording")
    d.find_element(By.ID, "approve-selected").click()
    wait_for(d, lambda d: "1 set to approved" in d.find_element(By.ID, "done").text,
             what="the approval")
    d.find_element(By.ID, f"pick-{aug[1]}").click()
    d.find_element(By.ID, "reject-selected").click()
    wait_for(d, lambda d: "1 set to rejected" in d.find_element(By.ID, "done").text,
             what="the rejection")
    assert [_state(d, i) for i in aug] == ["approved", "rejected", "pending"]
    chosen = http.post("/v1/select", json={"pool": "lists", "question": "Reverse [7, 8].",
                                           "strategy": "all"}).json()["examples"]
    assert sorted(e["id"] for e in chosen) == sorted(seed_ids + [aug[0]])

    # the pool page links to its review: pending examples, edit one
    d.get(f"{base}/ui/pools/lists")
    d.find_element(By.ID, "review-link").click()
    wait_for(d, lambda d: d.find_element(By.ID, f"row-{aug[2]}"), what="the pending example")
    assert "1 pending, 1 approved, 1 rejected" in d.find_element(By.ID, "review-counts").text
    d.find_element(By.ID, f"edit-{aug[2]}").click()
    answer = wait_for(d, lambda d: d.find_element(By.ID, "edit-answer"), what="the edit form")
    answer.clear()
    answer.send_keys("ans = [4, 5]")
    d.find_element(By.ID, "save-example").click()
    wait_for(d, lambda d: "WrongAnswer" in d.find_element(By.TAG_NAME, "body").text,
             what="the failed check's reason")
    assert http.get(f"/v1/pools/lists/examples/{aug[2]}").json()["answer"] == "ans = [4, 5][::-1]"

    d.get(f"{base}/ui/review/pools/lists/examples/{aug[2]}")
    question = d.find_element(By.ID, "edit-question")
    question.clear()
    question.send_keys("Reverse the two-item list [4, 5].")
    d.find_element(By.CSS_SELECTOR, "#edit-state option[value=approved]").click()
    d.find_element(By.ID, "edit-reason").send_keys("tightened")
    d.find_element(By.ID, "save-example").click()
    wait_for(d, lambda d: d.find_element(By.ID, "done").text == "saved", what="the saved edit")
    assert d.find_element(By.ID, "state").text == "approved"
    history = [(row.get_attribute("data-action"), row.text)
               for row in d.find_elements(By.CSS_SELECTOR, "#history tr.event")]
    assert [a for a, _ in history] == ["created", "edited"]
    assert "anonymous (127.0.0.1)" in history[1][1] and "tightened" in history[1][1]
    assert "Reverse the two-item list" in history[1][1]
    got = http.get(f"/v1/pools/lists/examples/{aug[2]}").json()
    assert got["question"] == "Reverse the two-item list [4, 5]." and got["review_state"] == "approved"

    # the pool's option, from its review page
    d.get(f"{base}/ui/review/pools/lists")
    d.find_element(By.ID, "require-approval").click()
    d.find_element(By.ID, "save-options").click()
    wait_for(d, lambda d: "approval before selection: off" in d.find_element(By.ID, "done").text,
             what="the option saved")
    assert http.get("/v1/pools/lists").json()["require_approval"] is False
