"""A headless Chromium from the distribution's packages, driven by Playwright (which downloads nothing here).

Tests that need it skip, saying why, where the browser or the Playwright package is missing.
"""

from __future__ import annotations

import contextlib
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.support.service_process import Service, wait_for

CHROMIUM_NAMES = ("chromium", "chromium-browser")
CHROMIUM_ARGS = [
    "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
    "--disable-sync", "--no-first-run",
]  # fmt: skip
PAGE_LINE = re.compile(r"serving the web page on (http://\S+/)")
BROWSER_NICENESS = 10  # the browser yields the CPU to the service and the simulated bus, whose timing matters


def chromium_path() -> str:
    """The distribution's Chromium, or skip the test."""
    for name in CHROMIUM_NAMES:
        found = shutil.which(name)
        if found:
            return found
    pytest.skip("no Chromium on this machine (apt-get install chromium); the browser tests need it")


@contextlib.contextmanager
def chromium() -> Iterator[Any]:
    """A launched headless Chromium at a low priority (Playwright gives it a fresh profile)."""
    sync_api = pytest.importorskip("playwright.sync_api", reason="the browser tests need the playwright package")
    path = chromium_path()
    with tempfile.TemporaryDirectory(prefix="armd-browser-") as directory:
        wrapper = Path(directory) / "chromium"
        wrapper.write_text(f'#!/bin/sh\nexec nice -n {BROWSER_NICENESS} {path} "$@"\n')
        wrapper.chmod(0o755)
        with sync_api.sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=str(wrapper), headless=True, args=CHROMIUM_ARGS)
            try:
                yield browser
            finally:
                browser.close()


def page_url(service: Service) -> str:
    """The web page's address, from the service's log once it has started serving it."""
    wait_for(lambda: PAGE_LINE.search(service.log()), what="the web page to be served")
    match = PAGE_LINE.search(service.log())
    assert match is not None
    return match.group(1)
