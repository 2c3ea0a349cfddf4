"""The built documentation site in a real headless browser: Debian's Chromium, driven
through chromedriver by selenium. The index and every task page load, their local links
resolve (to a page, and to an anchor on it where they name one), their images load, and
a screenshot of each is not blank.

Runs in ``.venv-docs`` after ``make docs`` (``make test-docs``, part of ``make test``);
the main venv, which has no selenium, skips it. Needs Debian's ``chromium`` and
``chromium-driver``: without them it skips, unless ``RCDPR_REQUIRE_BROWSER=1`` (as
``.ci/run`` sets), which turns their absence, or an unbuilt site, into a failure. The
screenshots are kept beside the site (``build/docs/screenshots``).
"""

from __future__ import annotations

import functools
import io
import os
import re
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import unquote, urlsplit

import numpy as np
import pytest

pytest.importorskip("selenium", reason="the site's browser test runs in .venv-docs: make test-docs")

from PIL import Image
from selenium import webdriver
from selenium.webdriver.chrome.service import Service

from rcdpr_env.envs.scenes import task_names
from tests.docs.docs_testlib import ROOT

CHROMIUM, CHROMEDRIVER = Path("/usr/bin/chromium"), Path("/usr/bin/chromedriver")
SITE = Path(os.environ.get("RCDPR_DOCS_SITE", ROOT / "build" / "docs" / "html")).resolve()
REQUIRED = os.environ.get("RCDPR_REQUIRE_BROWSER") == "1"


def _unavailable() -> str | None:
    """Why the test cannot run here, or None."""
    if not CHROMIUM.is_file() or not CHROMEDRIVER.is_file():
        return "needs Debian's chromium and chromium-driver (apt install chromium chromium-driver)"
    if not (SITE / "index.html").is_file():
        return f"no site at {SITE}: make docs"
    return None


if (reason := _unavailable()) is not None:
    if REQUIRED:
        raise RuntimeError(f"RCDPR_REQUIRE_BROWSER=1 but the test cannot run: {reason}")
    pytest.skip(reason, allow_module_level=True)

PAGES = ["index.html", "tasks/index.html", *(f"tasks/{task}.html" for task in task_names())]
"""The index, the tasks' index and a page per registered task."""


@pytest.fixture(scope="module")
def browser(tmp_path_factory: pytest.TempPathFactory) -> Iterator[webdriver.Chrome]:
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        "--window-size=1280,1024",
        f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}",
    ):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    driver.set_page_load_timeout(60)
    yield driver
    driver.quit()


@functools.cache
def _anchors(path: Path) -> set[str]:
    """The ids an HTML file defines (what a ``#fragment`` may name)."""
    return set(re.findall(r'\bid="([^"]+)"', path.read_text(errors="replace")))


def _not_blank(png: bytes) -> None:
    pixels = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)
    assert pixels.shape[0] > 500 and pixels.shape[1] > 1000
    assert pixels.std() > 10, "the screenshot is one flat colour"
    colours = len(np.unique(pixels.reshape(-1, 3), axis=0))
    assert colours > 50, f"the screenshot holds only {colours} colours"


@pytest.mark.parametrize("page", PAGES)
def test_the_page_loads_its_links_resolve_and_it_is_not_blank(
    browser: webdriver.Chrome, page: str
) -> None:
    path = SITE / page
    assert path.is_file(), f"{page} was not built"
    browser.get(path.as_uri())
    assert browser.execute_script("return document.readyState") == "complete"
    assert browser.title and "rcdpr-env" in browser.title
    heading = browser.execute_script("return document.querySelector('article h1').innerText")
    assert heading.strip()

    hrefs = browser.execute_script(
        "return Array.from(document.querySelectorAll('a[href]'), a => a.href)"
    )
    local = [href for href in hrefs if href.startswith("file://")]
    assert local, "no local links"
    for href in local:
        parts = urlsplit(href)
        target = Path(unquote(parts.path))
        assert target.exists(), f"{page}: link to {href}, which does not exist"
        if parts.fragment and target.is_file() and target.suffix == ".html":
            assert unquote(parts.fragment) in _anchors(target), f"{page}: no anchor in {href}"

    broken = browser.execute_script(
        "return Array.from(document.images).filter(i => !(i.complete && i.naturalWidth > 0))"
        ".map(i => i.src)"
    )
    assert broken == [], f"{page}: images that did not load: {broken}"

    png = browser.get_screenshot_as_png()
    shots = SITE.parent / "screenshots"
    shots.mkdir(exist_ok=True)
    (shots / page.replace("/", "_").replace(".html", ".png")).write_bytes(png)
    _not_blank(png)


def test_every_task_page_is_linked_from_the_tasks_index(browser: webdriver.Chrome) -> None:
    browser.get((SITE / "tasks" / "index.html").as_uri())
    hrefs = set(
        browser.execute_script(
            "return Array.from(document.querySelectorAll('article a[href]'), a => a.href)"
        )
    )
    for task in task_names():
        assert (SITE / "tasks" / f"{task}.html").as_uri() in hrefs, task


def test_a_task_page_shows_its_clip(browser: webdriver.Chrome) -> None:
    task = task_names()[0]
    browser.get((SITE / "tasks" / f"{task}.html").as_uri())
    sizes = browser.execute_script(
        "return Array.from(document.querySelectorAll('article img'),"
        " i => [i.src, i.naturalWidth, i.naturalHeight])"
    )
    assert any(src.endswith(f"{task}.gif") and w > 100 and h > 100 for src, w, h in sizes)
