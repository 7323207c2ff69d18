"""The console under attack, through a served app on loopback as a browser or curl would reach it:
cross-site and cross-port form posts (CSRF: no token, a stolen or planted one, a foreign Origin),
sign-in guessing, a read key trying to store something, script in a report's Markdown or SVG,
and the Content-Security-Policy every page carries."""

from __future__ import annotations

import http.server
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from html.parser import HTMLParser

import httpx
import pytest
from selenium.webdriver.common.by import By
from sqlalchemy import func, select

from app.keys.store import create_key
from app.store.db import make_engine, make_sessionmaker
from app.store.models import LlmCacheEntry, LlmCall
from tests.conftest import _truncate
from tests.integration.api.serving import serve
from tests.integration.ui.browser import require_browser, start_browser, wait_for
from tests.integration.ui.ui_servers import csrf_token, offline_env

EVIL = "http://evil.example"


@pytest.fixture(scope="module")
def keyed(db_url, tmp_path_factory):
    _truncate(db_url)
    engine = make_engine(db_url)
    with make_sessionmaker(engine)() as session:
        read, _ = create_key(session, scope="read", name="reader")
        write, _ = create_key(session, scope="write", name="writer")
    engine.dispose()
    reports = tmp_path_factory.mktemp("reports")
    with serve(db_url, env={**offline_env(db_url), "EXEMPLAR_AUTH": "on",
                            "EXEMPLAR_REPORTS_DIR": str(reports)}) as server:
        server.read_key, server.write_key, server.reports = read, write, reports
        server.db_url = db_url
        yield server


@contextmanager
def signed_in(base: str, key: str) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=base, timeout=60) as client:
        token = csrf_token(client, "/ui/login")
        response = client.post("/ui/login", data={"key": key, "csrf_token": token, "next": "/ui"})
        assert response.status_code == 303, response.text
        yield client


def _pool_exists(base: str, key: str, name: str) -> bool:
    response = httpx.get(f"{base}/v1/pools/{name}", headers={"Authorization": f"Bearer {key}"})
    assert response.status_code in (200, 404), response.text
    return response.status_code == 200


def test_cross_site_posts_are_refused(keyed):
    base = keyed.base_url
    port = base.rsplit(":", 1)[1]
    with signed_in(base, keyed.write_key) as browser:
        token = csrf_token(browser)
        attacks = {
            # curl with the victim's cookie and even the page's token, from another site
            "evil-origin": {"headers": {"Origin": EVIL}, "token": token},
            # a page on another port of the same host (same site: SameSite=Strict lets the cookie go)
            "other-port": {"headers": {"Origin": f"http://127.0.0.1:{int(port) + 1}"}, "token": token},
            "other-port-referer": {"headers": {"Referer": f"http://127.0.0.1:{int(port) + 1}/x"},
                                   "token": token},
            "null-origin": {"headers": {"Origin": "null"}, "token": token},
            # the right origin but no token, or a made-up one
            "no-token": {"headers": {"Origin": base}, "token": None},
            "wrong-token": {"headers": {"Origin": base}, "token": "A" * 43},
        }
        for name, attack in attacks.items():
            data = {"name": name, "domain": "math"}
            if attack["token"]:
                data["csrf_token"] = attack["token"]
            response = browser.post("/ui/pools", data=data, headers=attack["headers"])
            assert response.status_code == 403, (name, response.status_code, response.text[:300])
            assert "refused" in response.text
            assert not _pool_exists(base, keyed.write_key, name), name
        # The htmx header carries the token as well as the field; a token bound to someone
        # else's cookie is worthless here.
        with httpx.Client(base_url=base, timeout=60) as other:
            foreign = csrf_token(other, "/ui/login")
        response = browser.post("/ui/pools", data={"name": "foreign", "domain": "math"},
                                headers={"X-CSRF-Token": foreign})
        assert response.status_code == 403 and not _pool_exists(base, keyed.write_key, "foreign")
        # The console's own form, as a browser sends it: accepted.
        ok = browser.post("/ui/pools", data={"name": "mine", "domain": "math", "csrf_token": token},
                          headers={"Origin": base})
        assert ok.status_code == 303, ok.text
        ok = browser.post("/ui/pools", data={"name": "mine2", "domain": "math"},
                          headers={"X-CSRF-Token": token, "HX-Request": "true"})
        assert ok.status_code == 204 and ok.headers["HX-Redirect"] == "/ui/pools/mine2"
        # Delete needs the token too.
        gone = browser.post("/ui/pools/mine2/delete", data={"confirm": "mine2"},
                            headers={"Origin": EVIL})
        assert gone.status_code == 403 and _pool_exists(base, keyed.write_key, "mine2")

    # Sign-in has a token too: a form on another site cannot sign a browser in.
    with httpx.Client(base_url=base, timeout=60) as fresh:
        forged = fresh.post("/ui/login", data={"key": keyed.write_key, "next": "/ui"})
        assert forged.status_code == 403 and "exemplar_key" not in forged.headers.get("set-cookie", "")
        token = csrf_token(fresh, "/ui/login")
        forged = fresh.post("/ui/login", data={"key": keyed.write_key, "csrf_token": token},
                            headers={"Origin": EVIL})
        assert forged.status_code == 403


def test_a_read_key_stores_nothing_through_the_console(keyed):
    base = keyed.base_url
    writer = {"Authorization": f"Bearer {keyed.write_key}"}
    assert httpx.post(f"{base}/v1/pools", json={"name": "robot", "domain": "tabletop"},
                      headers=writer).status_code == 201
    # The API refuses it...
    api = httpx.post(f"{base}/v1/solve", json={"pool": "robot", "question": "put the red block in the bowl"},
                     headers={"Authorization": f"Bearer {keyed.read_key}"})
    assert api.status_code == 403
    with signed_in(base, keyed.read_key) as reader:
        token = csrf_token(reader, "/ui/solve")
        # ...and so does the console (it would enqueue a tabletop solve job).
        ui = reader.post("/ui/solve", data={"pool": "robot", "question": "put the red block in the bowl",
                                            "template": "pick_place", "csrf_token": token})
        assert ui.status_code == 403, ui.text[:300]
        selected = reader.get("/ui/select", params={"pool": "robot", "question": "stack the blocks"})
        assert selected.status_code == 403
    jobs = httpx.get(f"{base}/v1/jobs", headers=writer).json()
    assert sum(jobs["counts"].values()) == 0
    engine = make_engine(keyed.db_url)
    try:
        with engine.connect() as conn:
            assert conn.execute(select(func.count()).select_from(LlmCall)).scalar() == 0
            assert conn.execute(select(func.count()).select_from(LlmCacheEntry)).scalar() == 0
    finally:
        engine.dispose()


def test_every_console_page_has_a_content_security_policy(keyed):
    base = keyed.base_url
    with signed_in(base, keyed.write_key) as browser:
        for path in ("/ui", "/ui/pools", "/ui/select", "/ui/solve", "/ui/jobs", "/ui/reports",
                     "/ui/login", "/ui/pools/nope", "/ui/jobs/nope"):
            response = browser.get(path)
            csp = response.headers.get("content-security-policy", "")
            assert "script-src 'self'" in csp and "unsafe-inline" not in csp, (path, csp)
            assert "frame-ancestors 'none'" in csp and "object-src 'none'" in csp, path
            assert response.headers["x-content-type-options"] == "nosniff", path
            assert "<script>" not in response.text and " on" + "click=" not in response.text, path


def test_report_links_and_svg_cannot_run_script(keyed):
    base = keyed.base_url
    folder = keyed.reports / "math" / "m" / "2026-01-01"
    folder.mkdir(parents=True)
    (folder / "report.md").write_text(
        "# r\n\n[click](javascript:alert(document.cookie)) [js2](JaVaScRiPt:alert(1)) "
        "[ent](javascript&#58;alert(1)) [data](data:text/html;base64,PHNjcmlwdD5hbGVydCgxKTwvc2NyaXB0Pg==) "
        "[web](https://example.org/paper) [rel](plot.svg) ![pic](javascript:alert(1))\n\n"
        "<a href=\"javascript:alert(1)\">raw</a>\n", encoding="utf-8")
    (folder / "plot.svg").write_text(
        '<svg xmlns="http://www.w3.org/2000/svg"><script>alert(1)</script>'
        '<rect width="10" height="10" onload="alert(2)"/></svg>', encoding="utf-8")
    with signed_in(base, keyed.read_key) as browser:
        html = browser.get("/ui/reports/math/m/2026-01-01/").text
        article = html[html.index('id="report"'):html.index("</article>")]
        urls = _link_targets(article)
        assert urls == ["https://example.org/paper", "plot.svg"], urls  # the rest lost their link
        assert "click" in article and "data" in article  # their text stays
        assert "&lt;a href=" in article  # the raw HTML link is text
        svg = browser.get("/ui/reports/math/m/2026-01-01/plot.svg")
        assert svg.status_code == 200
        csp = svg.headers["content-security-policy"]
        assert csp.startswith("sandbox") and "default-src 'none'" in csp and "script" not in csp
        assert svg.headers["x-content-type-options"] == "nosniff"


def test_failed_sign_ins_are_rate_limited(keyed):
    """Last in this module: it leaves 127.0.0.1 locked out of signing in for a while."""
    base = keyed.base_url
    with httpx.Client(base_url=base, timeout=60) as guesser:
        token = csrf_token(guesser, "/ui/login")
        statuses = []
        for i in range(60):  # EXEMPLAR_RATE_LIMIT_FAILED_AUTH_PER_MINUTE (30) is the burst
            response = guesser.post("/ui/login", data={"key": f"exk_{i:012x}_" + "x" * 43,
                                                       "csrf_token": token})
            statuses.append(response.status_code)
            if response.status_code == 429:
                break
        assert statuses[-1] == 429 and set(statuses[:-1]) == {401} and len(statuses) > 5, statuses
        assert int(response.headers["retry-after"]) >= 1
        # Locked out: another unknown key is refused before it is looked up.
        again = guesser.post("/ui/login", data={"key": "exk_ffffffffffff_" + "y" * 43,
                                                "csrf_token": token})
        assert again.status_code == 429 and "exemplar_key" not in again.headers.get("set-cookie", "")


def _link_targets(html: str) -> list[str]:
    """Every href and src attribute in `html` (attributes only, not text that looks like one)."""
    found: list[str] = []

    class Links(HTMLParser):
        def handle_starttag(self, tag, attrs):
            found.extend(v or "" for k, v in attrs if k in ("href", "src"))

    Links().feed(html)
    return found


class _AttackPage(http.server.BaseHTTPRequestHandler):
    """A page on another port of 127.0.0.1 that plants its own CSRF cookie (cookies are shared
    by every port of a host) and auto-submits a form, with the matching token, to the console."""

    target = ""
    cookie = ""
    token = ""

    def do_GET(self) -> None:
        body = (f'<!doctype html><form id="f" method="post" action="{self.target}/ui/pools">'
                f'<input name="name" value="csrf-cross-port"><input name="domain" value="math">'
                f'<input name="csrf_token" value="{self.token}"></form>'
                '<script>document.getElementById("f").submit()</script>').encode()
        self.send_response(200)
        self.send_header("Content-Type", "text/html")
        self.send_header("Set-Cookie", f"exemplar_csrf={self.cookie}; Path=/ui")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *args) -> None:
        pass


@pytest.mark.browser
def test_a_page_on_another_port_cannot_post_a_form(db_url, tmp_path):
    """`make run`'s defaults (no keys on loopback): the page on another port even knows a valid
    cookie and token pair (it fetched one itself); the Origin check still refuses its post."""
    require_browser()
    _truncate(db_url)
    with serve(db_url, env=offline_env(db_url)) as server:
        base = server.base_url
        with httpx.Client(base_url=base, timeout=60) as attacker:
            token = csrf_token(attacker)
            cookie = attacker.cookies["exemplar_csrf"]
        handler = type("Attack", (_AttackPage,), {"target": base, "cookie": cookie, "token": token})
        evil = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        threading.Thread(target=evil.serve_forever, daemon=True).start()
        driver = start_browser(tmp_path / "profile")
        try:
            driver.get(f"http://127.0.0.1:{evil.server_address[1]}/")
            wait_for(driver, lambda d: d.current_url.startswith(base), what="the form to post")
            body = wait_for(driver, lambda d: d.find_element(By.TAG_NAME, "body").text, what="the answer")
            assert f"sent from http://127.0.0.1:{evil.server_address[1]}" in body, body
            assert httpx.get(f"{base}/v1/pools/csrf-cross-port").status_code == 404
            # The console's own form, in the same browser, still works.
            driver.get(f"{base}/ui/pools")
            driver.find_element(By.ID, "pool-name").send_keys("own-form")
            driver.find_element(By.CSS_SELECTOR, "#create-pool button").click()
            wait_for(driver, lambda d: d.current_url.endswith("/ui/pools/own-form"), what="the new pool")
        finally:
            driver.quit()
            evil.shutdown()
