"""Benchmark of the book build: a fresh build, then a rebuild after editing one chapter's prose.

Usage::

    python tools/bench_book.py [--fidelity paper|ci] [--jobs N] [--root DIR]

The book sources (_config.yml, _toc.yml, book/) are copied to ``ROOT/src``; the first
build runs with ``--no-cache --fresh`` (every notebook executed, HTML from scratch), then
one sentence is appended to a markdown cell of chapter 3 and the book is rebuilt with the
cache.  Prints both wall-clock times and the load average, since the machine may be shared.
Goals (issue 9): fresh paper-fidelity build <= 6 min on 2 cores, rebuild <= 30 s.
"""
from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
EDITED = "book/03_two_dof.ipynb"


def build(root: Path, src: Path, fidelity: str, jobs: int, *extra: str) -> float:
    cmd = [sys.executable, str(REPO / "tools" / "build_book.py"), "--fidelity", fidelity,
           "--root", str(root), "--source", str(src), "--jobs", str(jobs), *extra]
    start = time.perf_counter()
    subprocess.run(cmd, check=True, cwd=REPO)
    return time.perf_counter() - start


def edit_prose(notebook: Path) -> None:
    import nbformat

    nb = nbformat.read(notebook, as_version=4)
    cell = next(c for c in nb.cells if c.cell_type == "markdown")
    cell.source += "\n\n(A sentence added by the build benchmark.)"
    nbformat.write(nb, notebook)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", default="paper", choices=("ci", "paper"))
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--root", type=Path, default=None, help="scratch folder (default: a temporary one)")
    args = ap.parse_args(argv)
    root = (args.root or Path(tempfile.mkdtemp(prefix="saf-book-bench-"))).resolve()
    src = root / "src"
    if src.exists():
        shutil.rmtree(src)
    src.mkdir(parents=True)
    for name in ("_config.yml", "_toc.yml"):
        shutil.copy2(REPO / name, src / name)
    shutil.copytree(REPO / "book", src / "book", ignore=shutil.ignore_patterns(".ipynb_checkpoints"))
    load_before = os.getloadavg()
    fresh = build(root, src, args.fidelity, args.jobs, "--no-cache", "--fresh")
    edit_prose(src / EDITED)
    rebuild = build(root, src, args.fidelity, args.jobs)
    load_after = os.getloadavg()
    print(f"[bench] fidelity {args.fidelity}, {args.jobs} jobs, {os.cpu_count()} cores")
    print(f"[bench] fresh build (no cache, HTML from scratch): {fresh:.1f} s   (goal 360 s at paper fidelity)")
    print(f"[bench] rebuild after a prose edit of {EDITED}: {rebuild:.1f} s   (goal 30 s)")
    print(f"[bench] load average before {load_before[0]:.1f}, after {load_after[0]:.1f} "
          "(other processes share the cores when it exceeds the core count)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
