"""/docs and /redoc render in a browser with no network: Swagger UI and ReDoc come from the service
itself. Headless Chromium (Debian's `chromium`, installed by .ci/run) loads each page from the app
on loopback with every other host unresolvable, runs its scripts, and the DOM lists every
operation of openapi.json."""

from __future__ import annotations

import os
import shutil
import subprocess

import httpx
import pytest

from tests.integration.api.serving import serve

pytestmark = pytest.mark.browser

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def docs_server(tmp_path_factory):
    if CHROMIUM is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (.ci/run installs it with apt-get)")
        pytest.skip("chromium is not installed: apt-get install chromium (CI installs it)")
    from app.store.migrate import upgrade

    url = f"sqlite:///{tmp_path_factory.mktemp('docs') / 'docs.db'}"
    upgrade(url)
    with serve(url) as server:
        yield server


def dump_dom(url: str, profile_dir) -> str:
    """The page's DOM after its scripts ran (a virtual-time budget), loaded with no network:
    only 127.0.0.1 resolves."""
    proc = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run",
         f"--user-data-dir={profile_dir}", "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1",
         "--virtual-time-budget=20000", "--dump-dom", url],
        capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def operations(base_url: str) -> list[tuple[str, str, str]]:
    spec = httpx.get(f"{base_url}/openapi.json").json()
    return [(method, path, op["operationId"]) for path, item in spec["paths"].items()
            for method, op in item.items()]


def test_swagger_ui_lists_every_operation_offline(docs_server, tmp_path):
    html = httpx.get(f"{docs_server.base_url}/docs").text
    assert "cdn" not in html.lower() and "/static-offline-docs/swagger-ui-bundle.js" in html
    dom = dump_dom(f"{docs_server.base_url}/docs", tmp_path / "profile")
    ops = operations(docs_server.base_url)
    assert len(ops) >= 15
    for method, path, _ in ops:
        assert f'data-path="{path}"' in dom, f"/docs does not list {method.upper()} {path}"
    assert dom.count('class="opblock opblock-') >= len(ops)


def test_redoc_lists_every_operation_offline(docs_server, tmp_path):
    dom = dump_dom(f"{docs_server.base_url}/redoc", tmp_path / "profile")
    for _, _, operation_id in operations(docs_server.base_url):
        assert f"operation/{operation_id}" in dom, f"/redoc does not list {operation_id}"
