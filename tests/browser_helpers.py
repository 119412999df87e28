"""A page opened in Debian's Chromium, headless, driven by Playwright (never `playwright install`)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

sync_playwright = pytest.importorskip("playwright.sync_api", reason="the test extra's playwright is missing").sync_playwright
CHROMIUM = Path("/usr/bin/chromium")  # Debian's package; `make test` installs it when missing
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync"]
SCREENSHOTS = os.environ.get("LOLA_DATA_SCREENSHOTS")  # a folder: keep the screenshots there too (docs/img)


def open_page(p, args: list[str], viewport, seen: dict):
    """Debian's Chromium and a page whose console lines, page errors and requests land in `seen`."""
    browser = p.chromium.launch(executable_path=str(CHROMIUM), args=args)
    page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
    page.on("console", lambda m: seen["console"].append(f"{m.type}: {m.text}"))
    page.on("pageerror", lambda e: seen["console"].append(f"pageerror: {e}"))
    page.on("request", lambda r: seen["requests"].append(r.url))
    return browser, page


def _screenshot(page, tries: int = 3) -> bytes:
    """A PNG of the first screen. Headless Chromium now and then answers "Unable to capture
    screenshot" when no compositor frame is ready yet (seen once per full suite run, never alone):
    ask again after a frame's wait, and fail on the last try."""
    for attempt in range(tries):
        try:
            return page.screenshot(full_page=False)
        except Exception as e:  # playwright's Error; anything else re-raises below too
            if attempt == tries - 1 or "Unable to capture screenshot" not in str(e):
                raise
            page.wait_for_timeout(500)
    raise AssertionError("unreachable")


def render(html: Path, evaluate: str = "() => null", viewport=(1400, 1000), keep_as: str | None = None) -> dict:
    """Open `html` and wait for its own image check; returns console lines, requested URLs, what
    `evaluate` returned, and a PNG screenshot of the first screen."""
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} is missing: `apt-get install -y chromium` (make test does)")
    seen: dict = {"console": [], "requests": []}
    with sync_playwright() as p:
        browser, page = open_page(p, ARGS, viewport, seen)
        page.goto(Path(html).absolute().as_uri())
        page.wait_for_load_state("load")
        page.wait_for_function("document.body.hasAttribute('data-images-ok')")
        seen["images_ok"] = page.evaluate("document.body.dataset.imagesOk")
        seen["dom"] = page.evaluate(evaluate)
        seen["shot"] = _screenshot(page)
        browser.close()
    if SCREENSHOTS and keep_as:
        Path(SCREENSHOTS, keep_as).write_bytes(seen["shot"])
    return seen


def offsite(requests: list[str]) -> list[str]:
    return [u for u in requests if not u.startswith(("file://", "data:"))]
