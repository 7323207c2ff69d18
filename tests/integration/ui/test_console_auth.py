"""The console with API keys on: the login form stores the key in an HttpOnly cookie that the
key check honours on /ui only; a read key browses, and whatever stores something (selecting,
solving, creating, importing) needs write, as the API's POSTs do."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import httpx
import pytest
from selenium.webdriver.common.by import By

from app.keys.store import create_key
from app.store.db import make_engine, make_sessionmaker
from tests.conftest import _truncate
from tests.integration.api.serving import serve
from tests.integration.ui.browser import require_browser, start_browser, wait_for
from tests.integration.ui.ui_servers import csrf_token, offline_env

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def keyed(db_url):
    _truncate(db_url)
    engine = make_engine(db_url)
    with make_sessionmaker(engine)() as session:
        read, _ = create_key(session, scope="read", name="console reader")
        write, _ = create_key(session, scope="write", name="console writer")
    engine.dispose()
    with serve(db_url, env={**offline_env(db_url), "EXEMPLAR_AUTH": "on"}) as server:
        server.read_key, server.write_key = read, write
        yield server


@contextmanager
def login(base: str, key: str) -> Iterator[httpx.Client]:
    """A client signed in through the console's form (it keeps the cookie)."""
    with httpx.Client(base_url=base, timeout=60) as client:
        token = csrf_token(client, "/ui/login")
        response = client.post("/ui/login", data={"key": key, "next": "/ui/pools",
                                                  "csrf_token": token})
        assert response.status_code == 303 and response.headers["location"] == "/ui/pools"
        cookie = response.headers["set-cookie"].lower()
        assert "httponly" in cookie and "samesite=strict" in cookie and "path=/ui" in cookie
        yield client


def test_read_key_browses_but_stores_nothing(keyed):
    base = keyed.base_url
    anonymous = httpx.get(f"{base}/ui/pools")
    assert anonymous.status_code == 303
    assert anonymous.headers["location"] == "/ui/login?next=/ui/pools"
    assert httpx.get(f"{base}/ui/static/htmx.min.js").status_code == 200
    with httpx.Client(base_url=base, timeout=60) as stranger:
        bad = stranger.post("/ui/login", data={"key": "exk_000000000000_" + "x" * 43,
                                               "csrf_token": csrf_token(stranger, "/ui/login")})
    assert bad.status_code == 401 and "not valid" in bad.text

    writer = {"Authorization": f"Bearer {keyed.write_key}"}
    assert httpx.post(f"{base}/v1/pools", json={"name": "p", "domain": "math"},
                      headers=writer).status_code == 201
    assert httpx.post(f"{base}/v1/pools/p/examples", headers=writer, timeout=60, json={"examples": [
        {"question": "Tom has 3 apples and buys 2 more. How many?", "answer": "ans = 3 + 2"}]}
    ).status_code == 201

    with login(base, keyed.read_key) as reader:
        pools = reader.get("/ui/pools")
        assert pools.status_code == 200 and "/ui/pools/p" in pools.text and "· read" in pools.text
        assert reader.get("/ui/select", params={"pool": "p"}).status_code == 200  # the form
        # Running a selection or a solve stores LLM calls (and a tabletop job): write only.
        selected = reader.get("/ui/select", params={"pool": "p", "question": "Ann has 4 pens. How many?"})
        assert selected.status_code == 403 and "needs &#39;write&#39;" in selected.text
        token = csrf_token(reader, "/ui/solve")
        solve = reader.post("/ui/solve", data={"pool": "p", "question": "1 + 1?", "csrf_token": token})
        assert solve.status_code == 403 and "needs &#39;write&#39;" in solve.text
        refused = reader.post("/ui/pools", data={"name": "q", "domain": "math", "csrf_token": token})
        assert refused.status_code == 403 and "needs &#39;write&#39;" in refused.text
        refused = reader.post("/ui/pools/p/import", files={"file": ("x.jsonl", b"{}")},
                              data={"csrf_token": token})
        assert refused.status_code == 403
    jobs = httpx.get(f"{base}/v1/jobs", headers=writer).json()
    assert sum(jobs["counts"].values()) == 0  # the read key enqueued nothing
    # The cookie is the console's (Path=/ui); sent to the API anyway, it is not a key there.
    sneaked = httpx.get(f"{base}/v1/pools", headers={"Cookie": f"exemplar_key={keyed.read_key}"})
    assert sneaked.status_code == 401

    with login(base, keyed.write_key) as writer_ui:
        token = csrf_token(writer_ui)
        created = writer_ui.post("/ui/pools", data={"name": "q", "domain": "math", "csrf_token": token})
        assert created.status_code == 303 and created.headers["location"] == "/ui/pools/q"
        selected = writer_ui.get("/ui/select", params={"pool": "p", "question": "Ann has 4 pens. How many?"})
        assert selected.status_code == 200 and 'id="trace"' in selected.text
        out = writer_ui.post("/ui/logout", data={"csrf_token": csrf_token(writer_ui)})
        assert out.status_code == 303
        assert writer_ui.get("/ui/pools").status_code == 303  # signed out


def test_login_form_in_the_browser(keyed, tmp_path):
    require_browser()
    driver = start_browser(tmp_path / "profile")
    try:
        driver.get(keyed.base_url + "/ui/jobs")
        key_input = wait_for(driver, lambda d: d.find_element(By.ID, "key"), what="the login form")
        key_input.send_keys(keyed.read_key)
        key_input.submit()
        wait_for(driver, lambda d: d.current_url.endswith("/ui/jobs"), what="back to /ui/jobs")
        who = driver.find_element(By.CSS_SELECTOR, "header .who").text
        assert "read" in who
        assert driver.execute_script("return document.cookie") == ""  # HttpOnly
    finally:
        driver.quit()
