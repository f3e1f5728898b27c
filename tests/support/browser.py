"""Debian's Chromium driven by Playwright, for the browser tests and the front-end benchmark.

No browser is downloaded (``playwright install`` cannot reach its servers here): Playwright
launches the system's ``chromium`` (``FLEETDECK_CHROMIUM`` to use another binary), headless, with
its background services off, since this machine refuses every connection they would open.
Playwright gives each launch a fresh profile.
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
from collections.abc import Iterator
from pathlib import Path

from playwright.sync_api import Browser, ConsoleMessage, Error, Page, sync_playwright

from tests.support.fleet import ROOT

CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-quic",
    "--no-first-run",
]
SCREENSHOTS = ROOT / "var" / "screenshots"


class ChromiumMissing(RuntimeError):
    """No Chromium to drive."""


def chromium_path() -> str:
    """The Chromium binary: ``FLEETDECK_CHROMIUM``, else ``chromium`` on the PATH."""
    wanted = os.environ.get("FLEETDECK_CHROMIUM", "chromium")
    found = shutil.which(wanted)
    if found is None:
        raise ChromiumMissing(
            f"no Chromium found ({wanted!r}): install Debian's package 'chromium' "
            "(apt-get install chromium), or set FLEETDECK_CHROMIUM to a Chromium binary"
        )
    return found


@contextlib.contextmanager
def chromium() -> Iterator[Browser]:
    """A headless Chromium for the duration of the block."""
    path = chromium_path()
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=path, args=CHROMIUM_ARGS, headless=True)
        try:
            yield browser
        finally:
            browser.close()


class ConsoleWatch:
    """Every console error and uncaught exception of a page, so that a test can fail on them;
    :meth:`expect` names the errors a test causes on purpose (a dropped connection)."""

    def __init__(self, page: Page):
        self.errors: list[str] = []
        self._expected: list[re.Pattern[str]] = []
        page.on("console", self._console)
        page.on("pageerror", lambda error: self.errors.append(f"uncaught: {error}"))

    def _console(self, message: ConsoleMessage) -> None:
        if message.type != "error":
            return
        text = f"{message.text} ({message.location.get('url', '')})"
        if not any(p.search(text) for p in self._expected):
            self.errors.append(text)

    @contextlib.contextmanager
    def expect(self, *patterns: str) -> Iterator[None]:
        """Errors matching ``patterns`` are what the block causes on purpose: not counted."""
        compiled = [re.compile(p) for p in patterns]
        self._expected.extend(compiled)
        try:
            yield
        finally:
            for pattern in compiled:
                self._expected.remove(pattern)


def log_in(page: Page, base_url: str, username: str, password: str) -> None:
    """Through the login form, as a person does; ends on the page the login leads to."""
    page.goto(f"{base_url}/login")
    page.fill("input[name=username]", username)
    page.fill("input[name=password]", password)
    with page.expect_navigation(timeout=60_000):
        page.click("button[type=submit]")


def screenshot(page: Page, name: str) -> Path:
    """A PNG of the page in var/screenshots/, the tests' artefacts."""
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    path = SCREENSHOTS / f"{name}.png"
    try:
        page.screenshot(path=str(path))
    except Error as exc:  # a screenshot is an artefact: its failure must not hide the test's own
        print(f"screenshot {name} failed: {exc}")
    return path
