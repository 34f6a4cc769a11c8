"""`make lab` renders the book's MyST: JupyterLab with jupyterlab-myst, read by Chromium.

A JupyterLab server is started from the venv as ``make lab`` starts it (the reading copy
of ``tools/lab_book.py``, ``jupyter lab --notebook-dir=<it>``, ``--allow-root`` as root),
headless, on a free local port with a token, in a temporary folder.  The copy is made
without an executed build, so every glued value reads "run the notebook to see this
value".  Debian's
Chromium, driven by Playwright with every non-local request refused, opens chapter 1 and
checks that its markdown cells went through jupyterlab-myst: the roles ``{cite}``,
``{numref}`` and ``{eq}`` of the prose are rendered, not shown as raw text, as JupyterLab's
own markdown renderer would show them; that a chapter's glued values show as that
sentence and its citations as names, never as raw keys or warnings; and that opening a
chapter, with its kernel started, does not mark it modified.
"""
from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import pytest

from test_book_browser import CHROMIUM, CHROMIUM_ARGS

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tools"))

pytestmark = pytest.mark.browser

REPO = Path(__file__).resolve().parent.parent
CHAPTER = "01_overview.ipynb"
ROLES = ("{cite}", "{numref}", "{eq}")
SERVER_START_S = 90    # a loaded 2-core machine takes 5-20 s
RENDER_S = 60


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _api(base: str, token: str, path: str, method: str = "GET"):
    request = urllib.request.Request(f"{base}{path}", method=method,
                                     headers={"Authorization": f"token {token}"})
    with urllib.request.urlopen(request, timeout=5) as response:
        body = response.read()
    return json.loads(body) if body else None


def _stop(proc: subprocess.Popen, base: str, token: str) -> None:
    """Shut the kernels down (they run in sessions of their own), then the server's
    process group: SIGTERM, and SIGKILL if it has not ended within 15 s."""
    if proc.poll() is None:
        try:
            for kernel in _api(base, token, "/api/kernels"):
                _api(base, token, f"/api/kernels/{kernel['id']}", method="DELETE")
        except OSError:
            pass  # the server is not answering: the signals below still end it
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=15)
    except ProcessLookupError:
        pass
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=15)


@pytest.fixture(scope="module")
def lab():
    """(base URL, token) of a JupyterLab server on a copy of book/, ended afterwards."""
    jupyter = Path(sys.executable).parent / "jupyter"
    if not jupyter.exists():
        pytest.fail(f"no {jupyter}: run `make install`")
    work = Path(tempfile.mkdtemp(prefix="saf-book-lab-"))
    subprocess.run([sys.executable, str(REPO / "tools" / "lab_book.py"), "--out", str(work / "book"),
                    "--executed", str(work / "no-build")], check=True, capture_output=True)
    port, token = _free_port(), secrets.token_hex(16)
    base = f"http://127.0.0.1:{port}"
    # a home of its own: no user settings, workspaces or runtime files are read or left
    env = dict(os.environ, HOME=str(work), JUPYTER_CONFIG_DIR=str(work / "config"),
               JUPYTER_RUNTIME_DIR=str(work / "runtime"))
    cmd = [str(jupyter), "lab", f"--notebook-dir={work / 'book'}", "--no-browser",
           "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={port}", "--ServerApp.port_retries=0",
           f"--IdentityProvider.token={token}", "--LabApp.news_url=",
           "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate"]
    if os.geteuid() == 0:
        cmd.append("--allow-root")
    log = open(work / "lab.log", "w")
    proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + SERVER_START_S
        while True:
            if proc.poll() is not None:
                pytest.fail(f"jupyter lab exited ({proc.returncode}):\n"
                            + (work / "lab.log").read_text()[-3000:])
            try:
                _api(base, token, "/api/status")
                break
            except OSError:
                if time.monotonic() > deadline:
                    pytest.fail(f"jupyter lab did not answer within {SERVER_START_S} s:\n"
                                + (work / "lab.log").read_text()[-3000:])
                time.sleep(0.2)
        yield base, token
    finally:
        _stop(proc, base, token)
        log.close()
        shutil.rmtree(work, ignore_errors=True)


@pytest.fixture(scope="module")
def chromium():
    if not Path(CHROMIUM).exists():
        pytest.fail("chromium is not installed (apt-get install chromium; .ci/run does it)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


def test_lab_renders_myst_roles(lab, chromium):
    base, token = lab
    source = json.loads((REPO / "book" / CHAPTER).read_text())
    markdown = ["".join(c["source"]) for c in source["cells"] if c["cell_type"] == "markdown"]
    assert all(any(role in text for text in markdown) for role in ROLES), \
        f"{CHAPTER} no longer uses each of {ROLES}: pick a chapter that does"

    page = chromium.new_page(viewport={"width": 1400, "height": 1000})
    external = []

    def guard(route):
        if route.request.url.startswith((base + "/", "data:", "blob:")):
            route.continue_()
        else:
            external.append(route.request.url)
            route.abort()

    page.route("**/*", guard)
    page.set_default_timeout(RENDER_S * 1000)
    try:
        page.goto(f"{base}/lab/tree/{CHAPTER}?reset&token={token}")
        # jupyterlab-myst renders a markdown cell into a `.myst` widget, JupyterLab's own
        # renderer into `.jp-RenderedMarkdown`: wait for every cell to be rendered by either
        page.wait_for_function(
            "n => document.querySelectorAll('.jp-MarkdownCell .myst,"
            " .jp-MarkdownCell .jp-RenderedMarkdown').length >= n", arg=len(markdown))
        rendered = page.eval_on_selector_all(
            ".jp-MarkdownCell .myst, .jp-MarkdownCell .jp-RenderedMarkdown",
            "nodes => nodes.map(n => [n.classList.contains('myst'), n.innerText])")
        eq_links = page.locator(".jp-MarkdownCell .myst a[href^='#eq-']").count()
    finally:
        page.close()
    raw = [(role, text[:200]) for _, text in rendered for role in ROLES if role in text]
    assert raw == [], "MyST roles shown as raw text in JupyterLab"
    assert [by_myst for by_myst, _ in rendered] == [True] * len(markdown), \
        "markdown cells not rendered by jupyterlab-myst"
    assert eq_links > 0  # {eq} became a link to its equation
    assert external == []


GLUED = "02_sdof_sign.ipynb"


def test_lab_shows_values_not_glue_keys_and_opens_unmodified(lab, chromium):
    import re

    from lab_book import RUN_ME

    base, token = lab
    source = json.loads((REPO / "book" / GLUED).read_text())
    prose = "".join("".join(c["source"]) for c in source["cells"] if c["cell_type"] == "markdown")
    keys = set(re.findall(r"\{glue:text\}`([^`:]+)", prose))
    cites = set(re.findall(r"\{cite\}`([^`]+)`", prose))
    assert keys and cites, f"{GLUED} no longer glues values and cites: pick a chapter that does"
    page = chromium.new_page(viewport={"width": 1400, "height": 1000})
    page.set_default_timeout(RENDER_S * 1000)
    try:
        page.goto(f"{base}/lab/tree/{GLUED}?reset&token={token}")
        page.wait_for_selector(".jp-MarkdownCell .myst")
        # let the kernel start (JupyterLab writes its language_info then): the execution
        # indicator reports it idle; give it a few seconds more in any case
        try:
            page.wait_for_function("() => [...document.querySelectorAll('.jp-Notebook-ExecutionIndicator')]"
                                   ".some(e => e.getAttribute('data-status') === 'idle')",
                                   timeout=RENDER_S * 1000)
        except Exception:
            pass
        page.wait_for_timeout(5000)
        text = page.eval_on_selector_all(".jp-MarkdownCell .myst", "ns => ns.map(n => n.innerText).join('\\n')")
        dirty = page.locator(".lm-TabBar-tab.jp-mod-dirty").count()
    finally:
        page.close()
    shown_keys = sorted(k for k in keys if re.search(rf"(?<![\w.]){re.escape(k)}(?![\w])", text))
    assert shown_keys == [], "glue keys shown as text in JupyterLab"
    assert RUN_ME.strip("*") in text
    assert not any(c in text for c in cites), "citation keys shown as text"
    assert dirty == 0, "opening the notebook marked it modified"
