"""Headless Chromium driven by Selenium (Debian's chromium and chromium-driver, installed by
.ci/run), with no network: every host name but 127.0.0.1 fails to resolve."""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
DESKTOP = (1280, 800)
NARROW = (420, 900)


def require_browser() -> None:
    missing = [name for name, path in (("chromium", CHROMIUM), ("chromium-driver", CHROMEDRIVER))
               if path is None]
    if missing:
        message = f"{' and '.join(missing)} not installed: apt-get install chromium chromium-driver"
        if os.environ.get("CI"):
            pytest.fail(message + " (.ci/run installs them)")
        pytest.skip(message)


def start_browser(profile_dir: Path, size: tuple[int, int] = DESKTOP):
    """A headless Chromium at `size` (CSS pixels), its profile in `profile_dir`."""
    require_browser()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run",
                "--disable-dev-shm-usage", "--hide-scrollbars", f"--user-data-dir={profile_dir}",
                f"--window-size={size[0]},{size[1]}",
                "--host-resolver-rules=MAP * ~NOTFOUND , EXCLUDE 127.0.0.1"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})  # CSP violations land there
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_page_load_timeout(120)
    resize(driver, size)
    return driver


def resize(driver, size: tuple[int, int]) -> None:
    """Make the viewport (not the window) `size`: screenshots are exactly that."""
    driver.execute_cdp_cmd("Emulation.setDeviceMetricsOverride", {
        "width": size[0], "height": size[1], "deviceScaleFactor": 1, "mobile": size[0] < 600})


def wait_for(driver, condition: Callable[[Any], Any], timeout_s: float = 60.0, what: str = "") -> Any:
    """Poll `condition(driver)` until it is truthy; fail with the page's text if it never is."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            value = condition(driver)
        except Exception:  # noqa: BLE001 - the element may be mid-swap
            value = None
        if value:
            return value
        if time.monotonic() > deadline:
            body = driver.find_element("tag name", "body").text[:3000]
            raise AssertionError(f"timed out waiting for {what or condition}; page {driver.current_url}:\n{body}")
        time.sleep(0.1)


def image_loaded(driver, element_id: str) -> bool:
    return bool(driver.execute_script(
        "const i = document.getElementById(arguments[0]);"
        "return !!i && i.complete && i.naturalWidth > 0;", element_id))


def page_overflow(driver) -> int:
    """How many CSS pixels the page is wider than the window (0: nothing sticks out)."""
    return int(driver.execute_script(
        "return Math.max(document.documentElement.scrollWidth, document.body.scrollWidth)"
        " - window.innerWidth"))


def csp_violations(driver) -> list[str]:
    """The Content-Security-Policy violations the browser reported since the last call."""
    return [e["message"] for e in driver.get_log("browser")
            if "Content Security Policy" in e.get("message", "")]


def foreign_requests(driver, base_url: str) -> list[str]:
    """Resources the page loaded from anywhere but the service."""
    names = driver.execute_script(
        "return performance.getEntriesByType('resource').map(e => e.name)"
        ".concat([location.href]);")
    return [n for n in names if not n.startswith(base_url)]
