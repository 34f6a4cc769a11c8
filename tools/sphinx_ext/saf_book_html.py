"""Sphinx extension of the saf-book: page hygiene the themes leave to the project.

* Every ``<script>`` is emitted once per page.  sphinx-thebe's configuration script
  (``const THEBE_JS_URL = ...``) and sphinx-togglebutton's reach the page twice (once
  registered with file name ``None``, once with ``""``), so a page declared the constant
  twice: "Identifier 'THEBE_JS_URL' has already been declared".
* No ``<link rel="preload" as="font" crossorigin>``: pydata-sphinx-theme preloads the
  Font Awesome web fonts, but the icons are drawn by Font Awesome's script (SVG) and a
  CORS preload of a ``file://`` URL fails in Chromium, so a book read from disk logged
  three errors per page.

* ``static/saf-book.css``: on a phone an equation's number goes above it, so the
  equation gets the whole column.

The build script copies this folder into the staging folder's ``_ext/`` (``_config.yml``
names the extension under ``sphinx.local_extensions``).
"""
from __future__ import annotations

import re
from pathlib import Path

FONT_PRELOAD = re.compile(r'[ \t]*<link rel="preload" as="font"[^>]*>\n?')


def _unique_scripts(app, pagename, templatename, context, doctree):
    scripts = context.get("script_files")
    if not scripts:
        return
    seen, unique = set(), []
    for js in scripts:
        # registered twice, once with filename None and once with "" (same script)
        key = (str(getattr(js, "filename", js) or ""),
               tuple(sorted(getattr(js, "attributes", {}).items())))
        if key not in seen:
            seen.add(key)
            unique.append(js)
    scripts[:] = unique


def _drop_font_preloads(app, exception):
    if exception is not None or app.builder.format != "html":
        return
    for page in Path(app.outdir).rglob("*.html"):
        text = page.read_text(encoding="utf-8")
        cleaned = FONT_PRELOAD.sub("", text)
        if cleaned != text:
            page.write_text(cleaned, encoding="utf-8")


def _add_static(app, config):
    config.html_static_path.append(str(Path(__file__).parent / "static"))


def setup(app):
    app.connect("config-inited", _add_static)
    app.add_css_file("saf-book.css")
    # early: the event stops at the first handler that returns a template name
    app.connect("html-page-context", _unique_scripts, priority=100)
    app.connect("build-finished", _drop_font_preloads)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
