"""The console in a real headless browser, with no network, against the service on loopback and
a real `exemplar worker`: create a pool, import PoT's GSM8K prompts, search them, follow an
augmented example's lineage, run a selection and read its trace, open a finished tabletop job and
see both renders, watch an augment job's progress live, read a bench report.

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
    foreign_requests,
    image_loaded,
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


def test_pools_import_lineage_select_and_tabletop_job(console, browser, worker):
    base, d = console.base_url, browser

    # The first screen: / goes to the console.
    d.get(base + "/")
    wait_for(d, lambda d: d.current_url.rstrip("/").endswith("/ui"), what="/ -> /ui")
    assert "Pools" in d.find_element(By.TAG_NAME, "nav").text

    # Create a pool from the form.
    d.get(base + "/ui/pools")
    d.find_element(By.ID, "pool-name").send_keys("gsm8k")
    Select(d.find_element(By.ID, "pool-domain")).select_by_value("math")
    d.find_element(By.CSS_SELECTOR, "#create-pool button").click()
    wait_for(d, lambda d: d.current_url.endswith("/ui/pools/gsm8k"), what="the new pool's page")

    # Import PoT's nine GSM8K prompts as a file.
    d.find_element(By.ID, "import-file").send_keys(str(GSM8K_PROMPTS))
    d.find_element(By.CSS_SELECTOR, "#import-form button").click()
    banner = wait_for(d, lambda d: d.find_element(By.ID, "imported"), what="the import banner").text
    assert "9 records" in banner and "9 added" in banner, banner
    rows = d.find_elements(By.CSS_SELECTOR, "#examples tbody tr")
    assert len(rows) == 9 and all("seed" in r.text for r in rows)

    # Search questions as you type (htmx swaps the table; the URL follows).
    d.find_element(By.ID, "q").send_keys("ducks")
    wait_for(d, lambda d: len(d.find_elements(By.CSS_SELECTOR, "#examples tbody tr")) == 1,
             what="one example matching 'ducks'")
    assert "Janet" in d.find_element(By.ID, "examples").text
    assert "q=ducks" in d.current_url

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
    for strategy in ("top_k", "mmr", "fixed"):
        assert d.find_elements(By.CSS_SELECTOR, f"#baseline-{strategy} ol li a"), strategy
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
    wait_for(d, lambda d: d.find_element(By.ID, "job-status").text == "succeeded", timeout_s=240,
             what="the tabletop job to succeed")
    assert d.find_element(By.ID, "verdict").text == "success"
    wait_for(d, lambda d: image_loaded(d, "render-before") and image_loaded(d, "render-after"),
             what="both renders")
    assert "put_first_on_second" in d.find_element(By.ID, "actions").text
    shoot(d, "tabletop-job", console.db_url)

    d.get(f"{base}/ui/jobs")
    shoot(d, "jobs", console.db_url)
    d.get(f"{base}/ui")
    shoot(d, "home", console.db_url)
    d.get(f"{base}/ui/pools/gsm8k")
    shoot(d, "pool", console.db_url)
    d.get(f"{base}/ui/pools/gsm8k/examples/{stage3}")
    shoot(d, "lineage", console.db_url)
    assert foreign_requests(d, base) == []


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
        assert "1 / 4 seeds" in d.find_element(By.ID, "augment-progress").text
        queue.heartbeat(lease, lease_s=60, progress={"examples_done": 3, "examples_total": 4,
                                                     "accepted": 5, "rejected": 2, "skipped": 0,
                                                     "llm_calls": 20})
        wait_for(d, lambda d: "3 / 4 seeds" in d.find_element(By.ID, "augment-progress").text,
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
                          "question": "How many pears?", "answer": "ans = 2 + 2"}],
            "skipped": []})
        assert queue.complete(lease, result.as_json(), progress={
            "examples_done": 4, "examples_total": 4, "accepted": 1, "rejected": 1, "skipped": 0,
            "llm_calls": 4})
        wait_for(d, lambda d: d.find_element(By.ID, "job-status").text == "succeeded",
                 timeout_s=20, what="the finished job")
        rejected = d.find_element(By.ID, "rejected").text
        assert "inconsistent_output" in rejected and "inferred 4 != seed 5" in rejected
        assert "How many apples" in d.find_element(By.ID, "accepted").text
        live = d.find_element(By.ID, "job").get_attribute("hx-trigger")
        assert not live  # a finished job stops polling
        shoot(d, "augment-job", console.db_url)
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
    (folder / "report.md").write_text(
        "# bench math: gsm8k\n\n| strategy | accuracy |\n|---|---|\n| scheme1 | 41.2 % |\n\n"
        "![accuracy against examples and tokens](accuracy_vs_cost.png)\n\n"
        "An LLM wrote <script>document.title='pwned'</script> once.\n", encoding="utf-8")
    d.get(f"{base}/ui/reports")
    d.find_element(By.LINK_TEXT, "math/gemma-3-270m/2026-01-02-gsm8k").click()
    report = wait_for(d, lambda d: d.find_element(By.ID, "report"), what="the report")
    assert "41.2 %" in report.find_element(By.TAG_NAME, "table").text
    wait_for(d, lambda d: d.execute_script(
        "const i = document.querySelector('#report img'); return i && i.naturalWidth === 64"),
        what="the plot")
    assert "<script>" in report.text and d.title != "pwned"  # raw HTML is shown, not run
    shoot(d, "report", console.db_url)
    assert foreign_requests(d, base) == []


def _add(base: str, question: str, *, parent: int, stage: int, iteration: int, similarity: float,
         answer: str = "ans = (16 - 3 - 4) * 2") -> int:
    response = httpx.post(f"{base}/v1/pools/gsm8k/examples", json={"examples": [{
        "question": question, "answer": answer, "origin": "augmented", "parent_id": parent,
        "stage": stage, "iteration": iteration,
        "metadata": {"augmentation": {"seed_id": parent, "attempt": 1, "similarity": similarity}}}]},
        timeout=60)
    assert response.status_code == 201, response.text
    return response.json()["created"][0]["id"]
