"""One build of the book per test session, shared by the tests/test_book*.py files.

The build runs ``tools/build_book.py`` at ci fidelity into ``_build/test/`` (so the
paper-fidelity ``make book`` result in ``_build/html`` is left alone).  Its execution cache
lives there too (``_build/test/_build/cache/ci``): a second run re-executes only the
notebooks whose code, ``saf_core`` or environment changed.  Set ``SAF_BOOK_REUSE=1`` to
reuse an existing test build as it is while iterating on the tests.
"""
from __future__ import annotations

import functools
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
TEST_ROOT = REPO / "_build" / "test"
REFERENCES = REPO / "tests" / "notebook_references"
SUMMARY_NOTEBOOKS = ("reproduction_status",)


@dataclass(frozen=True)
class BookBuild:
    root: Path
    returncode: int
    log: str

    @property
    def html(self) -> Path:
        return self.root / "_build" / "html"

    @property
    def records(self) -> Path:
        return self.root / "_build" / "records"

    @property
    def timings(self) -> dict:
        return json.loads((self.root / "_build" / "timings.json").read_text())

    def pages(self) -> list[Path]:
        return sorted(self.html.rglob("*.html"))


def chapter_notebooks() -> list[str]:
    """Stems of the notebooks in the book's table of contents that record results
    (all but the summary pages)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("build_book", REPO / "tools" / "build_book.py")
    build_book = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(build_book)
    found = build_book.toc_files(REPO)
    stems = [Path(f).name for f in found if (REPO / f"{f}.ipynb").exists()]
    return sorted(s for s in stems if s not in SUMMARY_NOTEBOOKS)


@functools.lru_cache(maxsize=None)
def build_book() -> BookBuild:
    log_file = TEST_ROOT / "build.log"
    if os.environ.get("SAF_BOOK_REUSE") == "1" and (TEST_ROOT / "_build" / "html" / "index.html").exists():
        return BookBuild(TEST_ROOT, 0, log_file.read_text() if log_file.exists() else "")
    TEST_ROOT.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run(
        [sys.executable, str(REPO / "tools" / "build_book.py"), "--fidelity", "ci", "--root", str(TEST_ROOT)],
        cwd=REPO, capture_output=True, text=True)
    log = proc.stdout + proc.stderr
    log_file.write_text(log)
    return BookBuild(TEST_ROOT, proc.returncode, log)
