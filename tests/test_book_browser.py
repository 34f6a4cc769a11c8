"""Headless Chromium (Debian's package, driven by Playwright) reads the built book.

Checks, with the network cut off: math is typeset by the vendored MathJax, every image
has decoded (naturalWidth > 0), and moving a static slider changes the frame shown.
"""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import pytest

from _book_build import build_book

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def html_root():
    build = build_book()
    assert build.returncode == 0, build.log[-4000:]
    return build.html


@pytest.fixture(scope="module")
def browser():
    if not Path(CHROMIUM).exists():
        pytest.fail("chromium is not installed (apt-get install chromium; .ci/run does it)")
    from playwright.sync_api import sync_playwright

    profile = tempfile.mkdtemp(prefix="saf-book-chromium-")
    with sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS,
            viewport={"width": 1280, "height": 1000})
        yield context
        context.close()
    shutil.rmtree(profile, ignore_errors=True)


def open_page(browser, path: Path):
    """Open a built page; any request that is not to a local file fails the test."""
    page = browser.new_page()
    external = []

    def guard(route):
        url = route.request.url
        if url.startswith(("file:", "data:", "blob:")):
            route.continue_()
        else:
            external.append(url)
            route.abort()

    page.route("**/*", guard)
    page.on("requestfailed", lambda request: external.append("failed: " + request.url))
    page.goto(path.as_uri(), wait_until="load")
    return page, external


def widget_pages(html_root: Path) -> list[Path]:
    return sorted(p for p in html_root.rglob("*.html")
                  if "application/vnd.jupyter.widget-view+json" in p.read_text())


def test_math_is_typeset(browser, html_root):
    page, external = open_page(browser, html_root / "book" / "01_overview.html")
    page.wait_for_selector("mjx-container", timeout=30000)
    n_math = page.locator("mjx-container").count()
    # Raw TeX left behind would mean MathJax did not run on it.
    leftover = page.locator("div.math:not(:has(mjx-container))").count()
    page.close()
    assert n_math >= 5 and leftover == 0
    assert external == []


def test_every_image_shows(browser, html_root):
    pages = [p for p in sorted((html_root / "book").glob("*.html")) if "<img" in p.read_text()]
    assert pages
    broken = []
    for path in pages:
        page, external = open_page(browser, path)
        page.wait_for_load_state("load")
        sizes = page.eval_on_selector_all(
            "img", "imgs => imgs.filter(i => !i.closest('.jupyter-widgets, .widget-subarea')).map(i => [i.currentSrc.slice(-60), i.complete, i.naturalWidth])")
        broken += [(path.name, s) for s in sizes if not (s[1] and s[2] > 0)]
        assert external == [], (path.name, external)
        page.close()
    assert broken == []


# The src of the first slider frame currently shown (a Stack shows one child at a time).
VISIBLE_FRAME = """() => {
    const imgs = [...document.querySelectorAll('.jupyter-widgets img')];
    const shown = imgs.filter(i => i.offsetParent !== null && i.naturalWidth > 0);
    return shown.length ? shown[0].src : '';
}"""


def visible_frame(page) -> str:
    return page.evaluate(VISIBLE_FRAME)


def test_static_slider_switches_frames(browser, html_root):
    pages = widget_pages(html_root)
    assert pages, "no page has a widget"
    page, external = open_page(browser, pages[0])
    handle = page.locator(".noUi-handle").first
    handle.wait_for(state="visible", timeout=60000)
    page.wait_for_function(f"() => ({VISIBLE_FRAME})() !== ''", timeout=60000)
    before = visible_frame(page)
    readout_before = page.locator(".widget-readout").first.inner_text()
    handle.focus()
    page.keyboard.press("ArrowRight")
    # The jslink runs in the browser: the stack must show another frame, no kernel involved.
    page.wait_for_function(f"(old) => {{ const now = ({VISIBLE_FRAME})(); return now !== '' && now !== old; }}",
                           arg=before, timeout=20000)
    after = visible_frame(page)
    readout_after = page.locator(".widget-readout").first.inner_text()
    page.close()
    assert before and after and after != before
    assert readout_after != readout_before
    assert external == []
