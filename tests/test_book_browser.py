"""Headless Chromium (Debian's package, driven by Playwright) reads the built book.

Checks, with the network cut off: math is typeset by the vendored MathJax, every image
has decoded (naturalWidth > 0), moving a static slider changes the frame shown, the sliders
fit a 390 px phone with symbol labels and chapter 3's thresholds as frames, no page
logs a console error or throws, the table-of-contents and page-contents buttons open
what they name on a phone and on a desktop, the footer shows, and every display
equation fits its column at 390 px and 1400 px.  For readers (issue 19): the prose never
writes the relay force with a minus sign, no page pans sideways on a phone, no table is
cut at 1400 px (and one wider than a phone scrolls in a box with a visible cue), no code
block is cut at 1400 px, and the smallest text of every figure is at least 10 CSS px at
1400 px and 9 CSS px at 390 px.
"""
from __future__ import annotations

import re
import shutil
import tempfile
from pathlib import Path

import pytest

from _book_build import build_book

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]

pytestmark = pytest.mark.browser
#: A page of 2 MB (the widget pages, with their frames) can take more than the default
#: 30 s to load on the shared 2-core machine under load (measured: load average 20+).
NAVIGATION_S = 120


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


def open_page(browser, path: Path, errors: list | None = None):
    """Open a built page; any request that is not to a local file fails the test.
    Console errors and uncaught exceptions are appended to ``errors`` if given."""
    page = browser.new_page()
    page.set_default_timeout(NAVIGATION_S * 1000)
    external = []
    if errors is not None:
        page.on("console", lambda msg: errors.append(f"console: {msg.text[:300]}")
                if msg.type == "error" else None)
        page.on("pageerror", lambda exc: errors.append(f"pageerror: {str(exc)[:300]}"))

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


# Every slider's description, readout and right edge, and every widget frame's right edge.
SLIDER_GEOMETRY = """() => ({
    sliders: [...document.querySelectorAll('.widget-slider')].map(s => ({
        label: (s.querySelector('.widget-label') || {}).innerText || '',
        readout: (s.querySelector('.widget-readout') || {}).innerText || '',
        right: s.getBoundingClientRect().right})),
    frames: [...document.querySelectorAll('.jupyter-widgets img')]
        .filter(i => i.offsetParent !== null).map(i => i.getBoundingClientRect().right),
})"""


def test_static_sliders_fit_a_phone_name_symbols_and_hold_the_thresholds(browser, html_root):
    pages = {p.stem: p for p in widget_pages(html_root)}
    assert "03_two_dof" in pages, sorted(pages)
    geometry = {}
    for name, path in pages.items():
        page, _ = open_page(browser, path)
        page.set_viewport_size({"width": 390, "height": 900})
        page.locator(".noUi-handle").first.wait_for(state="visible", timeout=60000)
        geometry[name] = page.evaluate(SLIDER_GEOMETRY)
        if name == "03_two_dof":  # step the q slider from its first frame to its last
            handle = page.locator(".noUi-handle").first
            handle.focus()
            for _ in range(60):
                page.keyboard.press("ArrowLeft")
            readouts = [page.locator(".widget-readout").first.inner_text()]
            for _ in range(60):
                page.keyboard.press("ArrowRight")
                readouts.append(page.locator(".widget-readout").first.inner_text())
        page.close()
    for name, geo in geometry.items():
        assert geo["sliders"] and geo["frames"], name
        assert all(s["right"] <= 390 for s in geo["sliders"]), (name, geo["sliders"])
        assert all(right <= 390 for right in geo["frames"]), (name, geo["frames"])
        assert not any("~" in s["label"] for s in geo["sliders"]), (name, geo["sliders"])
    # chapter 3's bistable interval 1/2 < q < 2: both ends are frames of their own
    assert "0.5" in readouts and "2" in readouts, readouts
    labels = {s["label"] for geo in geometry.values() for s in geo["sliders"]}
    assert {"q₁", "q₂", "q̃₂", "q̃₄", "q̃"} <= labels, labels


def book_pages(html_root: Path) -> list[Path]:
    """Every page of the book (theme templates copied into _static/ are not pages)."""
    return sorted(p for p in html_root.rglob("*.html") if "_static" not in p.relative_to(html_root).parts)


def settle(page, path: Path) -> None:
    """Wait until MathJax has typeset the page and, on widget pages, the widgets render."""
    text = path.read_text()
    if 'class="math' in text:
        page.wait_for_function("() => window.MathJax && MathJax.startup && MathJax.startup.promise"
                               " && document.querySelectorAll('div.math:not(:has(mjx-container))').length === 0",
                               timeout=30000)
    if "application/vnd.jupyter.widget-view+json" in text:
        page.locator(".widget-slider, .widget-readout").first.wait_for(state="attached", timeout=60000)
    page.wait_for_timeout(300)  # late errors of asynchronous scripts


def test_no_console_errors_on_any_page(browser, html_root):
    pages = book_pages(html_root)
    assert len(pages) > 5
    found = {}
    for path in pages:
        errors: list[str] = []
        page, external = open_page(browser, path, errors)
        settle(page, path)
        page.close()
        if errors or external:
            found[str(path.relative_to(html_root))] = errors + external
    assert found == {}


def test_error_collector_sees_errors(browser, tmp_path):
    # The collector itself: a page that throws and one that logs an error are both caught.
    bad = tmp_path / "bad.html"
    bad.write_text("<html><body><script>console.error('boom')</script>"
                   "<script>const A = 1;</script><script>const A = 2;</script></body></html>")
    errors: list[str] = []
    page, _ = open_page(browser, bad, errors)
    page.wait_for_timeout(200)
    page.close()
    assert any("boom" in e for e in errors) and any("already been declared" in e for e in errors)


SHOWN = """(selector) => {
    // Is some link of `selector` on screen and not covered by anything else?
    for (const a of document.querySelectorAll(selector)) {
        const r = a.getBoundingClientRect();
        if (r.width < 1 || r.height < 1) continue;
        const x = r.left + Math.min(r.width / 2, 20), y = r.top + r.height / 2;
        if (x < 0 || y < 0 || x > innerWidth || y > innerHeight) continue;
        const top = document.elementFromPoint(x, y);
        if (top && (top === a || a.contains(top))) return true;
    }
    return false;
}"""
TOC_LINKS = ".bd-sidebar-primary .bd-docs-nav a"
CONTENTS_LINKS = ".bd-sidebar-secondary .bd-toc-nav a"


def visible_button(page, selector: str):
    buttons = page.locator(selector)
    for i in range(buttons.count()):
        if buttons.nth(i).is_visible():
            return buttons.nth(i)
    return None


def shown(page, selector: str) -> bool:
    return page.evaluate(SHOWN, selector)


def click_until(page, button, selector: str, want: bool) -> bool:
    button.click()
    try:
        page.wait_for_function(f"(s) => ({SHOWN})(s) === {str(want).lower()}", arg=selector, timeout=3000)
    except Exception:
        pass
    return shown(page, selector)


@pytest.mark.parametrize("width", [390, 800, 1000, 1400])
def test_navigation_buttons_open_what_they_name(browser, html_root, width):
    path = html_root / "book" / "03_two_dof.html"
    page, external = open_page(browser, path)
    page.set_viewport_size({"width": width, "height": 900})
    page.wait_for_timeout(500)
    # one bar of buttons above the article: no theme header with a second search box
    headers = page.evaluate("() => [...document.querySelectorAll('.bd-header')]"
                            ".filter(h => h.getBoundingClientRect().height > 1).length")
    searches = page.evaluate("() => [...document.querySelectorAll('.search-button-field, .search-button,"
                             " form.bd-search input')].filter(e => e.offsetParent !== null"
                             " && e.getBoundingClientRect().width > 0).length")
    # the table of contents (☰)
    toc = visible_button(page, ".primary-toggle")
    assert toc is not None, "no visible ☰ button"
    if shown(page, TOC_LINKS):      # wide screens show it: the button hides it, then back
        assert not click_until(page, toc, TOC_LINKS, False), "☰ did not hide the contents"
        page.wait_for_timeout(400)
    toc = visible_button(page, ".primary-toggle")
    assert click_until(page, toc, TOC_LINKS, True), "☰ did not show the table of contents"
    page.keyboard.press("Escape")
    page.reload(wait_until="load")
    page.wait_for_timeout(300)
    # the page contents: a button where it is folded away, shown beside the text otherwise
    contents = visible_button(page, ".secondary-toggle")
    if contents is not None:
        assert click_until(page, contents, CONTENTS_LINKS, True), "page-contents button did nothing"
    else:
        assert shown(page, CONTENTS_LINKS), "page contents neither shown nor behind a button"
    page.close()
    assert headers == 0 and searches <= 1, (headers, searches)
    assert external == []


def test_extra_footer_shows(browser, html_root):
    page, external = open_page(browser, html_root / "book" / "01_overview.html")
    footer = page.locator(".extra_footer")
    assert footer.count() == 1
    footer.scroll_into_view_if_needed()
    assert footer.is_visible() and "saf_core" in footer.inner_text()
    page.close()


MATH_OVERFLOW = """() => [...document.querySelectorAll('div.math')].map(div => {
    const mj = div.querySelector('mjx-container');
    const column = div.closest('.bd-article').getBoundingClientRect();
    const style = getComputedStyle(div.closest('.bd-article'));
    const left = column.left + parseFloat(style.paddingLeft), right = column.right - parseFloat(style.paddingRight);
    let lo = Infinity, hi = -Infinity;
    for (const el of mj.querySelectorAll('mjx-math, mjx-mtd, mjx-mlabeledtr mjx-mtd, mjx-tag, mjx-labels')) {
        const r = el.getBoundingClientRect();
        if (r.width > 0) { lo = Math.min(lo, r.left); hi = Math.max(hi, r.right); }
    }
    const scrolls = mj.scrollWidth > mj.clientWidth + 1 || div.scrollWidth > div.clientWidth + 1;
    const label = (div.querySelector('.eqno') || {}).textContent || div.id || div.textContent.slice(0, 40);
    return {label: label.replace('#', ''), width: Math.round(hi - lo), column: Math.round(right - left),
            fits: !scrolls && lo >= left - 1 && hi <= right + 1};
}).filter(m => !m.fits)"""


@pytest.mark.parametrize("width", [390, 1400])
def test_display_math_fits_the_column(browser, html_root, width):
    pages = [p for p in book_pages(html_root) if '<div class="math' in p.read_text()]
    assert pages
    too_wide = {}
    for path in pages:
        page, _ = open_page(browser, path)
        page.set_viewport_size({"width": width, "height": 900})
        settle(page, path)
        page.wait_for_timeout(300)  # MathJax re-lays out after the resize
        bad = page.evaluate(MATH_OVERFLOW)
        page.close()
        if bad:
            too_wide[path.name] = [f"{m['label']}: {m['width']} px > {m['column']} px" for m in bad]
    assert too_wide == {}


SHOWN_IMAGES = """async () => {
    const out = [];
    const figures = '.bd-article .cell_output img, .bd-article figure img, .bd-article .jupyter-widgets img';
    for (const img of document.querySelectorAll(figures)) {
        if (img.offsetParent === null || img.naturalWidth === 0) continue;  // hidden frames
        let data = null;
        if (!img.currentSrc.startsWith('file:')) {   // widget frames: blob: or data: URLs
            const buf = new Uint8Array(await (await fetch(img.currentSrc)).arrayBuffer());
            let s = '';
            for (let i = 0; i < buf.length; i += 8192) s += String.fromCharCode(...buf.subarray(i, i + 8192));
            data = btoa(s);
        }
        out.push({src: img.currentSrc, natural: img.naturalWidth,
                  shown: img.getBoundingClientRect().width, data: data,
                  widget: !!img.closest('.jupyter-widgets')});
    }
    return out;
}"""
#: Smallest text a reader should have to read, in CSS pixels.
MIN_TEXT_CSS_PX = 10.0


def smallest_text_on_screen(image: dict) -> float | None:
    """CSS-pixel size of the image's smallest text as shown: the pixel size the figure
    wrote into its PNG (saf_core.plotting.FONT_KEY) scaled by shown / natural width."""
    import base64
    import io
    from urllib.parse import unquote, urlparse

    from PIL import Image

    from saf_core.book.figures import FONT_KEY

    if image["data"] is not None:
        raw = base64.b64decode(image["data"])
    else:
        raw = Path(unquote(urlparse(image["src"]).path)).read_bytes()
    png = Image.open(io.BytesIO(raw))
    png.load()  # text chunks after the image data are read with it
    text_px = png.info.get(FONT_KEY)
    if text_px is None:
        return None
    return float(text_px) * image["shown"] / image["natural"]


def test_figure_text_size_reader(tmp_path):
    # The reading itself, on a figure drawn with 8 pt ticks at 90 dpi (10 px in the PNG),
    # shown at half its width: 5 CSS px.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from saf_core.book.figures import figure_png

    fig, ax = plt.subplots(figsize=(3, 2))
    ax.tick_params(labelsize=8)
    ax.set_xlabel("x", fontsize=12)
    png = tmp_path / "f.png"
    png.write_bytes(figure_png(fig, dpi=90))
    assert smallest_text_on_screen({"data": None, "src": png.as_uri(), "natural": 200, "shown": 100}) \
        == pytest.approx(5.0)


#: Smallest text on a 390 px phone, in CSS pixels.
MIN_TEXT_PHONE_CSS_PX = 9.0


def figure_text_sizes(browser, html_root, width, widgets: bool):
    """[(where, CSS px or None)] for every figure shown at ``width``: page figures
    (``widgets=False``) or the frames of the static sliders (``widgets=True``)."""
    pages = [p for p in book_pages(html_root) if "<img" in p.read_text()
             or "<picture" in p.read_text()
             or "application/vnd.jupyter.widget-view+json" in p.read_text()]
    assert pages
    found = []
    for path in pages:
        page, _ = open_page(browser, path)
        page.set_viewport_size({"width": width, "height": 900})
        settle(page, path)
        for image in page.evaluate(SHOWN_IMAGES):
            if image["widget"] != widgets:
                continue
            where = f"{path.name}: {image['src'][-40:]} ({image['natural']} px shown at {image['shown']:.0f})"
            found.append((where, smallest_text_on_screen(image)))
        page.close()
    return found


@pytest.mark.parametrize("width, smallest", [(1400, MIN_TEXT_CSS_PX), (390, MIN_TEXT_PHONE_CSS_PX)])
def test_figure_text_is_legible(browser, html_root, width, smallest):
    found = figure_text_sizes(browser, html_root, width, widgets=False)
    assert len(found) > 10
    assert [w for w, size in found if size is None] == [], "figures without a recorded text size"
    small = [f"{w}: text {size:.1f} CSS px" for w, size in found if size is not None and size < smallest]
    assert small == []


@pytest.mark.parametrize("width, smallest", [(1400, MIN_TEXT_CSS_PX), (390, MIN_TEXT_PHONE_CSS_PX)])
def test_slider_frame_text_is_legible(browser, html_root, width, smallest):
    found = figure_text_sizes(browser, html_root, width, widgets=True)
    assert found
    assert [w for w, size in found if size is None] == [], "frames without a recorded text size"
    small = [f"{w}: text {size:.1f} CSS px" for w, size in found if size is not None and size < smallest]
    assert small == []


RELAY_WITH_MINUS = re.compile(r"-\s*\\varepsilon\s*(\\[,;!]\s*)?\\(mathrm|operatorname)\{sign\}")


def test_prose_writes_the_relay_force_with_a_plus_sign(html_root):
    # f = -eps sign(xdot_n) is Coulomb friction; the paper's relay force is +eps sign(xdot_n)
    assert RELAY_WITH_MINUS.search(r"f = -\varepsilon\,\mathrm{sign}(\dot x_3)")
    found = {p.name: m.group(0) for p in book_pages(html_root)
             for m in [RELAY_WITH_MINUS.search(p.read_text())] if m}
    assert found == {}


PANS = """() => {
    window.scrollTo(10000, window.scrollY);
    const panned = window.scrollX;
    window.scrollTo(0, window.scrollY);
    return {panned, width: document.documentElement.scrollWidth, viewport: window.innerWidth};
}"""


def test_no_page_pans_sideways_on_a_phone(browser, html_root):
    panning = {}
    for path in book_pages(html_root):
        page, _ = open_page(browser, path)
        page.set_viewport_size({"width": 390, "height": 900})
        settle(page, path)
        got = page.evaluate(PANS)
        page.close()
        if got["panned"] > 0 or got["width"] > got["viewport"]:
            panning[str(path.relative_to(html_root))] = \
                f"pans {got['panned']} px, content {got['width']} px wide"
    assert panning == {}


# Tables and code blocks of the article whose content is wider than their box: cut off
# (overflow hidden) or scrolled.  `cue` says whether a scrolled table shows the shadow of
# saf-book.css at the side that has more (a gradient background on its scrolling box).
CUT = r"""() => {
    const out = [];
    const article = document.querySelector('.bd-article');
    if (!article) return out;
    const col = article.getBoundingClientRect();
    for (const el of article.querySelectorAll('table, pre')) {
        if (el.offsetParent === null) continue;
        let box = el, worst = 0, cue = false;
        while (box && box !== article) {
            const extra = box.scrollWidth - box.clientWidth;
            if (extra > 1 && extra > worst) worst = extra;
            cue = cue || getComputedStyle(box).backgroundImage.includes('gradient');
            box = box.parentElement;
        }
        const r = el.getBoundingClientRect();
        const beyond = Math.round(r.right - col.right);
        if (worst > 1 || beyond > 1) {
            out.push({kind: el.tagName.toLowerCase(), hidden: Math.max(worst, beyond),
                      cue: cue,
                      text: el.innerText.slice(0, 60).replace(/\s+/g, ' ')});
        }
    }
    return out;
}"""


@pytest.mark.parametrize("width", [390, 1400])
def test_tables_and_code_are_not_cut(browser, html_root, width):
    cut = {}
    for path in book_pages(html_root):
        text = path.read_text()
        if "<table" not in text and "<pre" not in text:
            continue
        page, _ = open_page(browser, path)
        page.set_viewport_size({"width": width, "height": 900})
        settle(page, path)
        bad = page.evaluate(CUT)
        page.close()
        if width == 390:   # a phone: a wide table may scroll, in a box that shows it does
            bad = [b for b in bad if not (b["kind"] == "table" and b["cue"])
                   and b["kind"] != "pre"]
        if bad:
            cut[path.name] = [f"{b['kind']} '{b['text']}': {b['hidden']} px hidden" for b in bad]
    assert cut == {}
