"""Headless Chromium for the viewer's tests and benchmark: Debian's ``chromium`` and
``chromedriver`` (``FLEET_CHROMIUM`` and ``FLEET_CHROMEDRIVER`` name others), driven by
Selenium. ``browser()`` yields a driver, or skips the test with what to install."""

from __future__ import annotations

import contextlib
import os
import shutil
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

INSTALL = ("the viewer's browser tests need Chromium and its driver (Debian: apt-get install chromium "
           "chromium-driver; or set FLEET_CHROMIUM and FLEET_CHROMEDRIVER) and selenium (pip install -e '.[test]')")


def binaries() -> tuple[str, str] | None:
    """``(chromium, chromedriver)`` paths, or None where either is missing."""
    chrome = os.environ.get("FLEET_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")
    driver = os.environ.get("FLEET_CHROMEDRIVER") or shutil.which("chromedriver")
    return (chrome, driver) if chrome and driver else None


@contextlib.contextmanager
def browser(width: int = 1400, height: int = 900, skip=pytest.skip) -> Iterator:
    """A headless Chromium window of ``width`` x ``height``; ``skip(reason)`` where there is none."""
    found = binaries()
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        found = None
    if found is None:
        skip(INSTALL)
        return
    options = webdriver.ChromeOptions()
    options.binary_location = found[0]
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                f"--window-size={width},{height}", "--force-device-scale-factor=1"):
        options.add_argument(arg)
    driver = webdriver.Chrome(service=Service(found[1]), options=options)
    try:
        driver.set_script_timeout(600)
        yield driver
    finally:
        driver.quit()


def open_view(driver, page: Path, seconds: float = 300.0) -> None:
    """Load a ``fleet view`` page and wait until it has decoded its data (raises on its error)."""
    driver.get(page.resolve().as_uri())
    deadline = time.monotonic() + seconds
    while True:
        ready, error = driver.execute_script("return [document.body.dataset.ready, document.body.dataset.error]")
        if error:
            raise AssertionError(f"{page}: the page failed: {error}")
        if ready:
            return
        if time.monotonic() > deadline:
            raise AssertionError(f"{page}: not ready after {seconds:g} s")
        time.sleep(0.05)
