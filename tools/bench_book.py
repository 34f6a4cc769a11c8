"""Benchmark of the book build: a fresh build, then a rebuild after editing one chapter's prose.

Usage::

    python tools/bench_book.py [--fidelity paper|ci] [--jobs N] [--root DIR]

The book sources (_config.yml, _toc.yml, book/) are copied to ``ROOT/src``; the first
build runs with ``--no-cache --fresh`` (every notebook executed, HTML from scratch) and an
empty design cache (``SAF_CACHE_DIR=ROOT/saf-cache``: no inverse design is read from an
earlier run), then one sentence is appended to a markdown cell of chapter 3 and the book
is rebuilt with the cache.  Prints, for both, the wall-clock time, the CPU time (user +
sys of every process of the build) and the load average, and the CPU time of each
notebook's kernel: on a shared machine the wall time depends on the other jobs, the CPU
time much less.  Goals (issue 9): fresh paper-fidelity build <= 6 min on 2 cores,
rebuild <= 30 s.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
EDITED = "book/03_two_dof.ipynb"


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def build(root: Path, src: Path, fidelity: str, jobs: int, *extra: str) -> tuple[float, float]:
    """Run tools/build_book.py; (wall seconds, CPU seconds of all its processes)."""
    cmd = [sys.executable, str(REPO / "tools" / "build_book.py"), "--fidelity", fidelity,
           "--root", str(root), "--source", str(src), "--jobs", str(jobs), *extra]
    env = dict(os.environ, SAF_CACHE_DIR=str(root / "saf-cache"))
    start, cpu = time.perf_counter(), _children_cpu()
    subprocess.run(cmd, check=True, cwd=REPO, env=env)
    return time.perf_counter() - start, _children_cpu() - cpu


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
    if (root / "saf-cache").exists():
        shutil.rmtree(root / "saf-cache")
    load_before = os.getloadavg()
    fresh, fresh_cpu = build(root, src, args.fidelity, args.jobs, "--no-cache", "--fresh")
    load_fresh = os.getloadavg()
    kernels = json.loads((root / "_build" / "timings.json").read_text())
    edit_prose(src / EDITED)
    rebuild, rebuild_cpu = build(root, src, args.fidelity, args.jobs)
    load_after = os.getloadavg()
    print(f"[bench] {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, fidelity "
          f"{args.fidelity}, {args.jobs} jobs, {os.cpu_count()} cores")
    print(f"[bench] fresh build (no cache, empty design cache, HTML from scratch): {fresh:.1f} s "
          f"wall, {fresh_cpu:.1f} s CPU   (goal 360 s wall at paper fidelity)")
    for stem, cpu in sorted(kernels["cpu_seconds"].items(), key=lambda kv: -kv[1]):
        print(f"[bench]   {stem}: kernel CPU {cpu:.1f} s, wall {kernels['seconds'][stem]:.1f} s")
    print(f"[bench] rebuild after a prose edit of {EDITED}: {rebuild:.1f} s wall, "
          f"{rebuild_cpu:.1f} s CPU   (goal 30 s)")
    print(f"[bench] 1-min load average before {load_before[0]:.1f}, after the fresh build "
          f"{load_fresh[0]:.1f}, after the rebuild {load_after[0]:.1f}; the wall time is "
          f"at best CPU / {args.jobs} and grows with the load (other processes share the "
          f"cores when it exceeds the core count)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
