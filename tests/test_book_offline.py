"""The built book loads nothing from the network.

Every ``src``/``href`` of script, link, img, iframe, source, audio/video/embed and
object elements in every built page must be a relative path or a data: URI; so must
``url(...)`` references in the CSS the pages load.  Hyperlinks (<a href>) may point
anywhere: following them is the reader's choice.
"""
from __future__ import annotations

import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

from _book_build import build_book

RESOURCE_ATTRS = {
    "script": ("src",), "link": ("href",), "img": ("src", "srcset"), "iframe": ("src",),
    "source": ("src", "srcset"), "video": ("src", "poster"), "audio": ("src",),
    "embed": ("src",), "object": ("data",), "track": ("src",),
}
EXTERNAL = re.compile(r"^\s*(?:[a-z][a-z0-9+.-]*:)?//", re.I)


def is_external(url: str) -> bool:
    url = url.strip()
    return bool(EXTERNAL.match(url)) or url.lower().startswith(("http:", "https:", "ftp:"))


class ResourceCollector(HTMLParser):
    def __init__(self):
        super().__init__()
        self.resources: list[tuple[str, str, str]] = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        for name in RESOURCE_ATTRS.get(tag, ()):
            value = attrs.get(name)
            if not value:
                continue
            if tag == "link" and attrs.get("rel") in ("canonical",):
                continue
            for url in srcset_urls(value) if name == "srcset" else [value.strip()]:
                self.resources.append((tag, name, url))


def srcset_urls(value: str) -> list[str]:
    """The URLs of a ``srcset`` attribute, as the HTML standard splits it: a URL is a run
    of non-blank characters (a data URI keeps its comma), a candidate ends at a comma that
    closes a URL or a descriptor."""
    urls, want_url = [], True
    for token in value.split():
        if want_url:
            urls.append(token.rstrip(","))
        want_url = token.endswith(",")
    return urls


def built_pages(html_root: Path) -> list[Path]:
    """The book's pages (theme templates copied into _static/ are not pages)."""
    return sorted(p for p in html_root.rglob("*.html") if "_static" not in p.relative_to(html_root).parts)


@pytest.fixture(scope="module")
def html_root():
    build = build_book()
    assert build.returncode == 0, build.log[-4000:]
    return build.html


def test_detector_flags_cdn_urls():
    # The check itself: external forms are caught, local ones are not.
    for url in ("https://cdn.jsdelivr.net/npm/x.js", "//cdnjs.cloudflare.com/a.js", "http://x/y.css"):
        assert is_external(url)
    for url in ("../_static/x.js", "vendor/require.min.js", "data:image/png;base64,AAA", "#top"):
        assert not is_external(url)
    p = ResourceCollector()
    p.feed('<script src="https://cdn.x/a.js"></script><img src="a.png"><link rel="stylesheet" href="b.css">')
    assert p.resources == [("script", "src", "https://cdn.x/a.js"), ("img", "src", "a.png"),
                           ("link", "href", "b.css")]


def test_no_external_resources_in_pages(html_root):
    offenders = []
    pages = built_pages(html_root)
    assert len(pages) > 5
    for page in pages:
        parser = ResourceCollector()
        parser.feed(page.read_text(errors="replace"))
        offenders += [(str(page.relative_to(html_root)), tag, url)
                      for tag, _, url in parser.resources if is_external(url)]
    assert offenders == []


def test_srcset_urls_keep_data_uris_whole():
    assert srcset_urls("data:image/png;base64,AAAA") == ["data:image/png;base64,AAAA"]
    assert srcset_urls("a.png 1x, b.png 2x") == ["a.png", "b.png"]
    assert srcset_urls("a.png, data:image/png;base64,BB 2x") == ["a.png", "data:image/png;base64,BB"]


def test_local_resources_exist(html_root):
    missing = set()
    for page in built_pages(html_root):
        parser = ResourceCollector()
        parser.feed(page.read_text(errors="replace"))
        for tag, _, url in parser.resources:
            if url.startswith(("data:", "#")) or is_external(url):
                continue
            target = (page.parent / url.split("?")[0].split("#")[0]).resolve()
            if not target.exists():
                missing.add((str(page.relative_to(html_root)), url))
    assert sorted(missing) == []


def test_no_external_urls_in_loaded_css(html_root):
    offenders = []
    for css in sorted(html_root.rglob("*.css")):
        for url in re.findall(r"url\(\s*['\"]?([^'\")]+)", css.read_text(errors="replace")):
            if is_external(url):
                offenders.append((str(css.relative_to(html_root)), url))
        for url in re.findall(r"@import\s+(?:url\()?['\"]?([^'\")\s;]+)", css.read_text(errors="replace")):
            if is_external(url):
                offenders.append((str(css.relative_to(html_root)), url))
    assert offenders == []


def test_widget_pages_use_vendored_manager(html_root):
    pages = [p for p in built_pages(html_root) if "application/vnd.jupyter.widget-state+json" in p.read_text()]
    assert pages, "no page carries widget state: the static sliders are missing"
    for page in pages:
        text = page.read_text()
        assert "vendor/embed-amd.js" in text and "vendor/require.min.js" in text, page.name
