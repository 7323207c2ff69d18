"""The console in a real headless browser, with no network, against the service on loopback and
a real `exemplar worker`: create a pool, import PoT's GSM8K prompts, search, sort and page them,
follow an augmented example's lineage, run a selection and read its trace and each baseline's
overlap with it, open finished tabletop jobs (the outcome apart from the state: a task that
failed is not green), cancel a queued job, watch an augment job's progress live, read the reports
list and a report, delete a pool. Every page, at 1280 and at 420 px, must fit the window, and no
page may trip its Content-Security-Policy.

With EXEMPLAR_CONSOLE_SCREENSHOTS=<dir> the SQLite run also saves the pages as PNGs there at
1280x800 and 420x900 (docs/console.md shows them).
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import httpx
import pytest
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import Select

from app.augmentation.schemas import AugmentResult
from app.jobs.queue import JobQueue
from app.store.db import make_engine
from tests.conftest import _truncate
from tests.integration.api.serving import serve
from tests.integration.ui.browser import (
    DESKTOP,
    NARROW,
    csp_violations,
    foreign_requests,
    image_loaded,
    page_overflow,
    require_browser,
    resize,
    start_browser,
    wait_for,
)
from tests.integration.ui.ui_servers import Worker, offline_env

pytestmark = pytest.mark.browser

DATA = Path(__file__).resolve().parents[2] / "data"
GSM8K_PROMPTS = DATA / "pot" / "gsm8k_prompts.jsonl"
QUESTION = "A shop sells 12 pens a day for 5 days. How many pens does it sell?"
SHOTS = os.environ.get("EXEMPLAR_CONSOLE_SCREENSHOTS")


@pytest.fixture(scope="module")
def console(db_url, tmp_path_factory):
    """The service on loopback (reports in a temporary directory)."""
    require_browser()
    _truncate(db_url)
    tmp = tmp_path_factory.mktemp("console")
    reports = tmp / "reports"
    env = {**offline_env(db_url), "EXEMPLAR_REPORTS_DIR": str(reports)}
    with serve(db_url, env=env) as server:
        server.reports = reports
        server.db_url = db_url
        yield server


@pytest.fixture
def worker(console, tmp_path):
    """A real `exemplar worker` on the console's database."""
    proc = Worker(console.db_url, tmp_path / "worker.log")
    yield proc
    proc.stop()


@pytest.fixture
def browser(tmp_path):
    driver = start_browser(tmp_path / "profile")
    yield driver
    driver.quit()


def shoot(driver, name: str, db_url: str, scroll_to: str | None = None) -> None:
    """Save the page at both sizes (SQLite run only, when asked), scrolled to the element
    `scroll_to` (an id) or the top, then back to the desktop size."""
    if not SHOTS or not db_url.startswith("sqlite"):
        return
    folder = Path(SHOTS)
    folder.mkdir(parents=True, exist_ok=True)
    for label, size in (("desktop", DESKTOP), ("narrow", NARROW)):
        resize(driver, size)
        driver.execute_script("const e = arguments[0] && document.getElementById(arguments[0]);"
                              "if (e) e.scrollIntoView(); else window.scrollTo(0, 0);", scroll_to)
        driver.save_screenshot(str(folder / f"{name}-{label}.png"))
    resize(driver, DESKTOP)


def fits_both_widths(driver, what: str) -> None:
    """The page is no wider than the window at 1280 and at 420 px (lists stack or scroll
    inside their card), and it reported no CSP violation; back at the desktop size after."""
    for size in (DESKTOP, NARROW):
        resize(driver, size)
        overflow = page_overflow(driver)
        assert overflow <= 0, f"{what} is {overflow} px wider than the window at {size[0]} px"
    resize(driver, DESKTOP)
    assert csp_violations(driver) == [], what


def test_pools_import_lineage_select_and_tabletop_job(console, browser, worker):
    base, d = console.base_url, browser

    # The first screen: / goes to the console.
    d.get(base + "/")
    wait_for(d, lambda d: d.current_url.rstrip("/").endswith("/ui"), what="/ -> /ui")
    assert "Pools" in d.find_element(By.TAG_NAME, "nav").text

    # Create a pool from the form; a bad name gets the form's own rule, not the browser's.
    d.get(base + "/ui/pools")
    name = d.find_element(By.ID, "pool-name")
    name.send_keys("my pool!")
    d.find_element(By.CSS_SELECTOR, "#create-pool button").click()
    message = d.execute_script("return arguments[0].validationMessage", name)
    assert "letters, digits" in message, message
    assert d.current_url.endswith("/ui/pools")  # not sent
    name.clear()
    d.find_element(By.ID, "pool-name").send_keys("gsm8k")
    Select(d.find_element(By.ID, "pool-domain")).select_by_value("math")
    d.find_element(By.CSS_SELECTOR, "#create-pool button").click()
    wait_for(d, lambda d: d.current_url.endswith("/ui/pools/gsm8k"), what="the new pool's page")

    # Import PoT's nine GSM8K prompts as a file: the two whose programs fail are not stored.
    d.find_element(By.ID, "import-file").send_keys(str(GSM8K_PROMPTS))
    d.find_element(By.CSS_SELECTOR, "#import-form button").click()
    banner = wait_for(d, lambda d: d.find_element(By.ID, "imported"), what="the import banner").text
    assert "9 records" in banner and "7 added" in banner, banner
    assert "line 2 not stored: NameError" in banner and "line 4 not stored" in banner, banner
    rows = d.find_elements(By.CSS_SELECTOR, "#examples tbody tr")
    assert len(rows) == 7 and all("seed" in r.text for r in rows)
    assert d.find_element(By.ID, "example-count").text == "1–7 of 7 examples"

    # Sort by lines (the program's lines, the one meaning of "lines"): the longest first.
    Select(d.find_element(By.ID, "sort")).select_by_value("-lines")
    wait_for(d, lambda d: "sort=-lines" in d.current_url, what="the sorted table")
    lines = [int(c.text) for c in d.find_elements(By.CSS_SELECTOR, "#examples td[data-label='lines']")]
    assert lines == sorted(lines, reverse=True) and lines[-1] >= 1, lines

    # Search questions as you type (htmx swaps the table; the URL follows); the import banner
    # belongs to the import, not to the search.
    d.find_element(By.ID, "q").send_keys("ducks")
    wait_for(d, lambda d: len(d.find_elements(By.CSS_SELECTOR, "#examples tbody tr")) == 1,
             what="one example matching 'ducks'")
    assert "Janet" in d.find_element(By.ID, "examples").text
    assert "q=ducks" in d.current_url
    assert not d.find_elements(By.ID, "imported")
    assert d.find_element(By.ID, "example-count").text == "1–1 of 1 example matching"

    # An augmented branch (as an augment run stores it) shows as a tree with its scores.
    seed_id = httpx.get(f"{base}/v1/pools/gsm8k/examples", params={"q": "ducks"}).json()["items"][0]["id"]
    stage1 = _add(base, "Janet has ducks that lay 16 eggs each day. She eats 3 and bakes with 4; "
                  "she sells the rest at $2 each. How much does she earn daily?",
                  parent=seed_id, stage=1, iteration=0, similarity=0.91)
    stage3 = _add(base, "Janet's ducks lay 20 eggs per day. She eats 3 and bakes with 4, and "
                  "sells the rest for $2 each. How much does she make?", parent=stage1, stage=3,
                  iteration=1, similarity=0.77, answer="ans = (20 - 3 - 4) * 2")
    d.get(f"{base}/ui/pools/gsm8k/examples/{stage3}")
    tree = d.find_element(By.ID, "lineage")
    top = tree.find_element(By.XPATH, "./li")
    assert top.find_element(By.TAG_NAME, "a").text == f"#{seed_id}"
    nested = top.find_element(By.XPATH, "./ul/li")
    assert f"#{stage1}" in nested.text and "stage 1" in nested.text and "consistency 0.910" in nested.text
    deepest = nested.find_element(By.XPATH, "./ul/li")
    assert "current" in deepest.get_attribute("class")
    assert "stage 3 iter 1" in deepest.text and "consistency 0.770" in deepest.text

    # The select playground: Scheme 1's choice and trace beside top_k, mmr and fixed.
    d.get(f"{base}/ui/select?pool=gsm8k")
    d.find_element(By.ID, "select-question").send_keys(QUESTION)
    d.find_element(By.ID, "select-run").click()
    trace = wait_for(d, lambda d: d.find_element(By.ID, "trace"), timeout_s=120, what="the trace")
    steps = trace.find_elements(By.CSS_SELECTOR, "tbody tr")
    assert steps and "+#" in steps[0].text, trace.text
    stop = d.find_element(By.ID, "stop-reason").text
    assert stop in {"epsilon", "max_examples", "exhausted", "budget"}
    assert steps[-1].find_elements(By.TAG_NAME, "td")[-1].text == stop  # the last step says why
    chosen = d.find_elements(By.CSS_SELECTOR, "#scheme1 table.chosen tbody tr")
    assert chosen and len(chosen[0].find_elements(By.CSS_SELECTOR, "td.num")) == 5  # score + 4 metrics
    assert QUESTION in d.find_element(By.ID, "prompt").text
    s1 = {a.text for a in d.find_elements(By.CSS_SELECTOR, "#scheme1 table.chosen td.wide > a")}
    for strategy in ("top_k", "mmr", "fixed"):
        card = d.find_element(By.ID, f"baseline-{strategy}")
        overlap = int(card.find_element(By.CLASS_NAME, "overlap").get_attribute("data-overlap"))
        only = {a.text for a in card.find_elements(By.CSS_SELECTOR, "ol.only li > a")}
        assert not only & s1, strategy  # listed: what Scheme 1 did not pick
        total = int(card.find_element(By.TAG_NAME, "h3").text.split()[1])
        assert overlap + len(only) == total, (strategy, overlap, only, total)
    # Why the concept metric is 0 here (PoT's prompts have no concepts; the LLM is off).
    notices = d.find_element(By.ID, "scheme1").text
    assert "concept metric is 0" in notices or "concept and similarity metrics are 0" in notices
    if stop == "max_examples":
        assert "exemplar bench math --pool gsm8k" in d.find_element(By.ID, "uncalibrated").text
    assert "question=" in d.current_url  # the result is a link
    shoot(d, "select", console.db_url)
    shoot(d, "select-trace", console.db_url, scroll_to="trace")

    # A tabletop job run by the worker: its page, live until it finishes, then both renders.
    job = httpx.post(f"{base}/v1/execute", json={
        "kind": "tabletop", "code": "put_first_on_second('red block', 'blue bowl')",
        "task": {"template": "pick_place", "attributes": {"block": "red block", "target": "blue bowl"},
                 "seed": 1}}, timeout=60).json()
    d.get(f"{base}/ui/jobs")
    d.find_element(By.CSS_SELECTOR, f"a[href='/ui/jobs/{job['id']}']").click()
    wait_for(d, lambda d: d.find_element(By.ID, "job-status").get_attribute("data-status") == "succeeded",
             timeout_s=240, what="the tabletop job to finish")
    assert d.find_element(By.ID, "job-status").text == "finished"
    assert d.find_element(By.ID, "job-outcome").text == "task passed"
    assert "good" in d.find_element(By.ID, "job-outcome").get_attribute("class")
    assert d.find_element(By.ID, "verdict").text == "success"
    assert "put_first_on_second('red block', 'blue bowl')" in d.find_element(By.ID, "program").text
    assert "red block" in d.find_element(By.ID, "job-subject").text  # the robot's instruction
    wait_for(d, lambda d: image_loaded(d, "render-before") and image_loaded(d, "render-after"),
             what="both renders")
    assert len(d.find_elements(By.CSS_SELECTOR, "#job img")) == 2  # each render once
    assert "put_first_on_second" in d.find_element(By.ID, "actions").text
    shoot(d, "tabletop-job", console.db_url)
    fits_both_widths(d, "a tabletop job")

    # A program that runs fine but does not do the task: the job finished, its task failed,
    # and nothing about it is green.
    failed = httpx.post(f"{base}/v1/execute", json={
        "kind": "tabletop", "code": "say('I will not move')",
        "task": {"template": "pick_place", "attributes": {"block": "red block", "target": "blue bowl"},
                 "seed": 1}}, timeout=60).json()
    d.get(f"{base}/ui/jobs/{failed['id']}")
    wait_for(d, lambda d: d.find_element(By.ID, "job-status").get_attribute("data-status") == "succeeded",
             timeout_s=240, what="the second tabletop job to finish")
    outcome = d.find_element(By.ID, "job-outcome")
    assert outcome.text == "task failed" and "bad" in outcome.get_attribute("class")
    green = "rgb(26, 127, 55)"  # --good
    for element in d.find_elements(By.CSS_SELECTOR, "#job-summary .badge, #job-summary .outcome"):
        assert element.value_of_css_property("color") != green, element.text
    shoot(d, "tabletop-failed-job", console.db_url)

    # The jobs list: what each job is about and what came of it, as columns.
    d.get(f"{base}/ui/jobs")
    row = d.find_element(By.CSS_SELECTOR, f"tr[data-job='{failed['id']}']")
    assert "task failed" in row.text and "finished" in row.text and "red block" in row.text
    assert "task passed" in d.find_element(By.CSS_SELECTOR, f"tr[data-job='{job['id']}']").text
    headers = [th.text for th in d.find_elements(By.CSS_SELECTOR, "#job-list th")]
    assert {"about", "pool", "strategy", "state", "outcome"} <= set(headers), headers
    shoot(d, "jobs", console.db_url)
    fits_both_widths(d, "the jobs list")

    d.get(f"{base}/ui")
    shoot(d, "home", console.db_url)
    fits_both_widths(d, "the home page")
    d.get(f"{base}/ui/pools")
    fits_both_widths(d, "the pools list")
    d.get(f"{base}/ui/pools/gsm8k")
    shoot(d, "pool", console.db_url)
    fits_both_widths(d, "a pool")
    d.get(f"{base}/ui/pools/gsm8k/examples/{stage3}")
    shoot(d, "lineage", console.db_url)
    fits_both_widths(d, "an example's lineage")
    d.get(f"{base}/ui/solve?pool=gsm8k")
    fits_both_widths(d, "the solve form")
    d.get(f"{base}/ui/select?pool=gsm8k&question=" + QUESTION.replace(" ", "+"))
    wait_for(d, lambda d: d.find_element(By.ID, "trace"), timeout_s=120, what="the selection")
    fits_both_widths(d, "a selection")
    assert foreign_requests(d, base) == []


def test_queued_job_says_where_it_waits_and_can_be_cancelled(console, browser):
    """No worker here: the job waits. Its page says so and why, and its cancel button works."""
    base, d = console.base_url, browser
    engine = make_engine(console.db_url)
    queue = JobQueue(engine)
    try:
        ahead = queue.enqueue("augment", {"pool": "gsm8k"})
        waiting = queue.enqueue("solve", {"pool": "gsm8k", "question": "How many pens?",
                                          "strategy": "mmr"})
        d.get(f"{base}/ui/jobs/{waiting}")
        assert d.find_element(By.ID, "job-status").text == "queued"
        place = d.find_element(By.ID, "queue-place").text
        assert "1 queued job ahead of it" in place and "exemplar worker" in place, place
        context = d.find_element(By.ID, "job-context").text
        assert "How many pens?" in context and "gsm8k" in context and "mmr" in context
        shoot(d, "queued-job", console.db_url)
        fits_both_widths(d, "a queued job")
        # The page refreshes itself every 2 s while the job waits: click the button it has now.
        wait_for(d, lambda d: d.find_element(By.ID, "cancel").click() or True, what="the cancel button")
        d.switch_to.alert.accept()  # "Cancel this solve job?"
        wait_for(d, lambda d: d.find_element(By.ID, "job-status").text == "cancelled",
                 what="the cancelled job")
        assert not d.find_elements(By.ID, "cancel")
        assert queue.get(waiting)["status"] == "cancelled"
        assert queue.get(ahead)["status"] == "queued"  # only that one
    finally:
        queue.request_cancel(ahead)
        queue.request_cancel(waiting)
        engine.dispose()


def test_augment_job_progress_is_live_and_lists_rejections(console, browser):
    """The job page polls while the job runs: progress the worker writes shows up without a
    reload, and once finished the accepted and rejected candidates, with the failed check."""
    base, d = console.base_url, browser
    engine = make_engine(console.db_url)
    queue = JobQueue(engine)
    try:
        job_id = queue.enqueue("augment", {"pool": "math"})
        # No worker runs here: the test holds the job as a worker would, writing its progress.
        lease = queue.claim("test-worker", lease_s=60, kinds=["augment"])
        assert lease is not None and lease.job_id == job_id
        queue.heartbeat(lease, lease_s=60, progress={"examples_done": 1, "examples_total": 4,
                                                     "accepted": 2, "rejected": 1, "skipped": 0,
                                                     "llm_calls": 9})
        d.get(f"{base}/ui/jobs/{job_id}")
        assert "1 of 4 seeds done" in d.find_element(By.ID, "augment-progress").text
        assert d.find_element(By.ID, "job-progress").text == \
            "1 of 4 seeds done: 2 accepted, 1 rejected, 9 LLM calls"  # words, not keys
        queue.heartbeat(lease, lease_s=60, progress={"examples_done": 3, "examples_total": 4,
                                                     "accepted": 5, "rejected": 2, "skipped": 0,
                                                     "llm_calls": 20})
        wait_for(d, lambda d: "3 of 4 seeds done" in d.find_element(By.ID, "augment-progress").text,
                 timeout_s=20, what="the progress to update without a reload")
        result = AugmentResult.model_validate({
            "pool": "math", "domain": "math", "stages": [1], "iterations": 1, "retries": 0,
            "counts": {"seeds": 4, "accepted": 1, "created": 1, "already_stored": 0, "rejected": 1,
                       "skipped": 0, "attempts": 2, "llm_calls": 4},
            "yield": 0.5, "llm_calls_per_accepted": 4.0,
            "accepted": [{"id": 7, "parent_id": 1, "seed_id": 1, "stage": 1, "iteration": 0,
                          "question": "How many apples are left?", "passage": None,
                          "answer": "ans = 5 - 2", "expected_output": 3, "stored": "created"}],
            "rejected": [{"seed_id": 2, "stage": 1, "iteration": 0, "attempt": 1,
                          "reason": "inconsistent_output", "detail": "inferred 4 != seed 5",
                          "question": "How many pears?", "answer": "ans = 2 + 2"}] + [
                         {"seed_id": 3, "stage": 3, "iteration": 1, "attempt": a,
                          "reason": "not_modifiable", "detail": f"modified program gave {a}",
                          "question": None, "answer": "ans = 1"} for a in range(3)],
            "skipped": []})
        assert queue.complete(lease, result.as_json(), progress={
            "examples_done": 4, "examples_total": 4, "accepted": 1, "rejected": 1, "skipped": 0,
            "llm_calls": 4})
        wait_for(d, lambda d: d.find_element(By.ID, "job-status").get_attribute("data-status") == "succeeded",
                 timeout_s=20, what="the finished job")
        assert d.find_element(By.ID, "job-outcome").text == "1 accepted"
        # Rejections grouped by the check they failed, the commonest first, with counts.
        groups = d.find_elements(By.CSS_SELECTOR, "#rejected details.reason")
        assert [g.get_attribute("data-reason") for g in groups] == ["not_modifiable", "inconsistent_output"]
        assert "× 3" in groups[0].text and "× 1" in groups[1].text
        groups[1].find_element(By.TAG_NAME, "summary").click()
        rejected = d.find_element(By.ID, "rejected").text
        assert "inconsistent_output" in rejected and "inferred 4 != seed 5" in rejected
        assert "How many apples" in d.find_element(By.ID, "accepted").text
        live = d.find_element(By.ID, "job").get_attribute("hx-trigger")
        assert not live  # a finished job stops polling
        shoot(d, "augment-job", console.db_url)
        fits_both_widths(d, "an augment job")
    finally:
        engine.dispose()


def test_reports_list_render_and_serve_plots(console, browser):
    base, d = console.base_url, browser
    d.get(f"{base}/ui/reports")
    assert "No bench reports yet" in d.find_element(By.ID, "no-reports").text

    folder = console.reports / "math" / "gemma-3-270m" / "2026-01-02-gsm8k"
    folder.mkdir(parents=True)
    from PIL import Image

    png = io.BytesIO()
    Image.new("RGB", (64, 32), (30, 90, 200)).save(png, format="PNG")
    (folder / "accuracy_vs_cost.png").write_bytes(png.getvalue())
    wide = "| strategy | " + " | ".join(f"measure number {i} (95 % CI)" for i in range(12)) + " |\n"
    wide += "|---" * 13 + "|\n" + "| fixed | " + " | ".join("12.3 % (10.0 % – 15.0 %)" for _ in range(12)) + " |\n"
    (folder / "report.md").write_text(
        "# bench math: gsm8k\n\nLLM **gemma-3-270m** at `x`; commit `abc`; 2026-01-02T10:20:30.\n\n"
        "| strategy | accuracy (95 % CI) |\n|---|---|\n| fixed | 38.0 % (30 % – 45 %) |\n"
        "| scheme1 | 41.2 % (33 % – 49 %) |\n\n"
        "![accuracy against examples and tokens](accuracy_vs_cost.png)\n\n" + wide + "\n"
        "An LLM wrote <script>document.title='pwned'</script> once.\n", encoding="utf-8")
    d.get(f"{base}/ui/reports")
    row = d.find_element(By.CSS_SELECTOR, "#reports tbody tr")
    assert "2026-01-02 10:20" in row.text  # the run's date, not the file's
    assert "scheme1: 41.2 % accuracy (best of 2)" in row.find_element(By.CLASS_NAME, "headline").text
    assert "gemma-3-270m" in row.text and "math" in row.text
    shoot(d, "reports", console.db_url)
    fits_both_widths(d, "the reports list")
    d.find_element(By.LINK_TEXT, "bench math: gsm8k").click()
    report = wait_for(d, lambda d: d.find_element(By.ID, "report"), what="the report")
    assert "41.2 %" in report.find_element(By.TAG_NAME, "table").text
    wait_for(d, lambda d: d.execute_script(
        "const i = document.querySelector('#report img'); return i && i.naturalWidth === 64"),
        what="the plot")
    assert "<script>" in report.text and d.title != "pwned"  # raw HTML is shown, not run
    shoot(d, "report", console.db_url)
    fits_both_widths(d, "a report with a wide table")
    resize(d, NARROW)  # the plot keeps a readable width, scrolling inside its paragraph
    assert d.execute_script("return document.querySelector('#report img').clientWidth") >= 600
    resize(d, DESKTOP)
    assert foreign_requests(d, base) == []


def test_delete_a_pool_after_confirming_its_name(console, browser):
    base, d = console.base_url, browser
    assert httpx.post(f"{base}/v1/pools", json={"name": "scratch", "domain": "tabletop",
                                                "description": "robot `CaP` prompts, **draft**"}).status_code == 201
    d.get(f"{base}/ui/pools")
    pools = httpx.get(f"{base}/v1/pools").json()["items"]
    totals = d.find_element(By.ID, "pool-totals").text
    assert totals == (f"{len(pools)} pool{'s' if len(pools) != 1 else ''} · "
                      f"{sum(p['example_count'] for p in pools)} examples"), totals
    row = d.find_element(By.XPATH, "//table[@id='pools']//a[text()='scratch']/ancestor::tr")
    assert row.find_element(By.CSS_SELECTOR, ".description code").text == "CaP"  # Markdown, not backticks
    d.get(f"{base}/ui/pools/scratch")
    d.find_element(By.CSS_SELECTOR, "#delete-pool summary").click()
    d.find_element(By.ID, "delete-confirm").send_keys("not-it")
    d.find_element(By.ID, "delete-run").click()
    alert = d.switch_to.alert
    assert "Delete pool scratch" in alert.text
    alert.accept()
    wait_for(d, lambda d: "type its name" in d.find_element(By.TAG_NAME, "body").text,
             what="the refusal naming the pool")
    assert httpx.get(f"{base}/v1/pools/scratch").status_code == 200  # still there
    d.get(f"{base}/ui/pools/scratch")
    d.find_element(By.CSS_SELECTOR, "#delete-pool summary").click()
    d.find_element(By.ID, "delete-confirm").send_keys("scratch")
    d.find_element(By.ID, "delete-run").click()
    d.switch_to.alert.accept()
    wait_for(d, lambda d: d.find_element(By.ID, "deleted"), what="the pools list after deleting")
    assert "Deleted pool scratch" in d.find_element(By.ID, "deleted").text
    assert httpx.get(f"{base}/v1/pools/scratch").status_code == 404


def _add(base: str, question: str, *, parent: int, stage: int, iteration: int, similarity: float,
         answer: str = "ans = (16 - 3 - 4) * 2") -> int:
    response = httpx.post(f"{base}/v1/pools/gsm8k/examples", json={"examples": [{
        "question": question, "answer": answer, "origin": "augmented", "parent_id": parent,
        "stage": stage, "iteration": iteration,
        "metadata": {"augmentation": {"seed_id": parent, "attempt": 1, "similarity": similarity}}}]},
        timeout=60)
    assert response.status_code == 201, response.text
    return response.json()["created"][0]["id"]
