"""What the console's pages rest on, over HTTP on both databases: question search and the job
listing in the API, lineage order, the reports directory's edges, errors as pages."""

from __future__ import annotations

import pytest

from app.errors import NotFound
from app.jobs.queue import JobQueue
from app.store.db import make_engine
from app.ui.reports import resolve
from tests.integration.ui.ui_servers import csrf_token


def _pool(client, name="p", examples=()):
    assert client.post("/v1/pools", json={"name": name, "domain": "math"}).status_code == 201
    if examples:
        response = client.post(f"/v1/pools/{name}/examples", json={"examples": list(examples)})
        assert response.status_code == 201, response.text
        return [e["id"] for e in response.json()["created"]]
    return []


def test_examples_search_by_question_text_case_insensitive_and_literal(client):
    _pool(client, examples=[{"question": "How many Apples?", "answer": "ans = 1"},
                            {"question": "How many pears?", "answer": "ans = 2"},
                            {"question": "What is 50% of 8?", "answer": "ans = 4"}])
    found = client.get("/v1/pools/p/examples", params={"q": "apples"}).json()["items"]
    assert [e["question"] for e in found] == ["How many Apples?"]
    assert [e["answer"] for e in client.get("/v1/pools/p/examples", params={"q": "50%"}).json()["items"]] == ["ans = 4"]
    assert client.get("/v1/pools/p/examples", params={"q": "%"}).json()["items"][0]["answer"] == "ans = 4"
    page = client.get("/ui/pools/p", params={"q": "PEARS"})
    assert page.status_code == 200 and "How many pears?" in page.text and "Apples" not in page.text


def test_job_listing_newest_first_with_counts(client, settings):
    engine = make_engine(settings.database.url)
    queue = JobQueue(engine)
    try:
        first = queue.enqueue("augment", {})
        second = queue.enqueue("solve", {})
        queue.request_cancel(first)
    finally:
        engine.dispose()
    listing = client.get("/v1/jobs").json()
    assert [j["id"] for j in listing["items"]] == [second, first]
    assert listing["counts"] == {"queued": 1, "running": 0, "succeeded": 0, "failed": 0, "cancelled": 1}
    assert [j["id"] for j in client.get("/v1/jobs", params={"status": "cancelled"}).json()["items"]] == [first]
    assert [j["id"] for j in client.get("/v1/jobs", params={"kind": "solve"}).json()["items"]] == [second]
    assert client.get("/v1/jobs", params={"kind": "other"}).status_code == 422
    assert client.get("/v1/jobs", params={"status": "done"}).status_code == 422
    page = client.get("/ui/jobs", params={"status": "queued"})
    assert page.status_code == 200 and second[:8] in page.text and first[:8] not in page.text
    assert 'hx-trigger="every 2s"' in page.text  # a queued job: the list refreshes itself


def test_console_export_and_job_image_answer_as_the_api_does(client, settings):
    _pool(client, examples=[{"question": "Q?", "answer": "ans = 1"}])
    ui, api = client.get("/ui/pools/p/export"), client.get("/v1/pools/p/export")
    assert ui.status_code == api.status_code == 200 and ui.text == api.text and '"Q?"' in ui.text
    assert ui.headers["content-disposition"] == api.headers["content-disposition"]
    assert client.get("/ui/pools/nope/export").status_code == 404
    engine = make_engine(settings.database.url)
    queue = JobQueue(engine)
    try:
        job_id = queue.enqueue("tabletop", {})
        lease = queue.claim("worker-1", lease_s=30)
        assert lease is not None and queue.complete(lease, {"success": True}, images={"after": b"png"})
    finally:
        engine.dispose()
    ui, api = (client.get(f"/ui/jobs/{job_id}/images/after"),
               client.get(f"/v1/jobs/{job_id}/images/after"))
    assert ui.status_code == api.status_code == 200 and ui.content == api.content == b"png"
    assert ui.headers["cache-control"] == api.headers["cache-control"]
    assert client.get(f"/ui/jobs/{job_id}/images/other").status_code == 404


def test_lineage_page_nests_stages_under_their_parents(client):
    (seed,) = _pool(client, examples=[{"question": "Seed question?", "answer": "ans = 1"}])
    def aug(q, parent, stage, it):
        return {"question": q, "answer": f"ans = {it + stage}",
                                            "origin": "augmented", "parent_id": parent, "stage": stage,
                                            "iteration": it}
    (s1,) = client.post("/v1/pools/p/examples", json={"examples": [aug("Rephrased?", seed, 1, 0)]}).json()["created"]
    (s2,) = client.post("/v1/pools/p/examples", json={"examples": [aug("Other answer?", s1["id"], 2, 0)]}).json()["created"]
    (s3,) = client.post("/v1/pools/p/examples", json={"examples": [aug("Modified?", s1["id"], 3, 1)]}).json()["created"]
    html = client.get(f"/ui/pools/p/examples/{s2['id']}").text
    tree = html[html.index('id="lineage"'):]
    order = [tree.index(f"#{i}<") for i in (seed, s1["id"], s2["id"], s3["id"])]
    assert order == sorted(order)
    assert tree.count("<ul>") == 2  # seed > stage 1 > (stage 2, stage 3)
    assert "stage 3 iter 1" in tree and 'class="current"' in tree


def test_reports_dir_empty_missing_and_no_way_out(client, services, tmp_path):
    services.settings.paths.reports_dir = tmp_path / "missing"
    assert "No bench reports yet" in client.get("/ui/reports").text
    root = tmp_path / "reports"
    (root / "math" / "m" / "d").mkdir(parents=True)
    (root / "math" / "m" / "d" / "report.md").write_text("# hi\n")
    (tmp_path / "secret.txt").write_text("no")
    services.settings.paths.reports_dir = root
    assert client.get("/ui/reports/math/m/d", follow_redirects=False).headers["location"] == "/ui/reports/math/m/d/"
    assert "<h1>hi</h1>" in client.get("/ui/reports/math/m/d/").text
    assert client.get("/ui/reports/%2e%2e/secret.txt").status_code == 404
    assert client.get("/ui/reports/math/m/d/..%2f..%2f..%2f..%2fsecret.txt").status_code == 404
    assert client.get("/ui/reports/math/m/d/report.py").status_code == 404
    for escape in ("../secret.txt", "math/../../secret.txt", str(tmp_path / "secret.txt")):
        with pytest.raises(NotFound):
            resolve(root, escape)


@pytest.mark.parametrize("htmx", [False, True])
def test_errors_are_pages_or_fragments(client, htmx):
    headers = {"HX-Request": "true"} if htmx else {}
    response = client.get("/ui/pools/nope", headers=headers)
    assert response.status_code == 404 and "pool &#39;nope&#39; not found" in response.text
    assert response.headers["content-type"].startswith("text/html")
    if htmx:
        assert response.headers["HX-Retarget"] == "#flash" and "<html" not in response.text
    assert client.get("/", follow_redirects=False).headers["location"] == "/ui"
    assert client.get("/ui/select", params={"pool": "nope", "question": "x?"}).status_code == 404


def test_static_assets_are_served_with_the_htmx_licence(client):
    assert client.get("/ui/static/htmx.min.js").text.startswith("var htmx=")
    assert "Zero-Clause BSD" in client.get("/ui/static/htmx.LICENSE.txt").text


def test_solve_page_shows_each_try_its_error_and_the_answer(settings, embedder, fake_llm_server):
    """The Solve page end to end over the real sandbox: the scripted LLM's first program crashes,
    the retry answers; the page shows both tries, the error sent back and the answer."""
    from fastapi.testclient import TestClient

    from app.main import create_app
    from app.services import build_services

    fake_llm_server.reply("eggs = 16 - 3\nans = eggs / undefined_name", "eggs = 16 - 3 - 4\nans = eggs * 2")
    services = build_services(settings.override(llm={
        "base_url": fake_llm_server.base_url, "model": "fake", "retries": 0}),
        embedder=embedder)
    try:
        with TestClient(create_app(services=services)) as client:
            _pool(client, "m", [{"question": "Tom has 3 apples and buys 2. How many?",
                                 "answer": "ans = 3 + 2"}])
            page = client.post("/ui/solve", data={
                "csrf_token": csrf_token(client, "/ui/solve"), "pool": "m", "strategy": "fixed", "retries": "1", "expected": "18",
                "question": "Janet has 16 eggs, eats 3 and bakes 4. She sells the rest at $2 each. "
                            "How many dollars does she make?"})
    finally:
        services.close()
    assert page.status_code == 200, page.text
    html = page.text
    assert 'id="answer">18' in html and "correct" in html
    assert "try 1:" in html and "try 2:" in html and "NameError" in html
    assert "sent back:" in html and "undefined_name" in html
