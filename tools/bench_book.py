"""Benchmark of the book build: a fresh build, then a rebuild after editing one chapter's prose.

Usage::

    python tools/bench_book.py [--fidelity paper|ci] [--jobs N] [--root DIR] [--runs K]

The book sources (_config.yml, _toc.yml, book/) are copied to ``ROOT/src``; the first
build runs with ``--no-cache --fresh`` (every notebook executed, HTML from scratch) and an
empty design cache (``SAF_CACHE_DIR=ROOT/saf-cache``: no inverse design is read from an
earlier run), then one sentence is appended to a markdown cell of chapter 3 and the book
is rebuilt with the cache.  Prints, for both, the wall-clock time, the CPU time (user +
sys of every process of the build) and the load average, and the CPU time of each
notebook's kernel: on a shared machine the wall time depends on the other jobs, the CPU
time much less.  With ``--runs K`` the whole measurement is repeated K times (each
fresh build from an empty cache) and the median and range of each quantity recorded.
The results, with the date, commit, machine and the load average of every run, go to
``benchmarks/results/book_build.json`` (key: the fidelity), which the book's
Performance page renders.  Goals: fresh paper-fidelity build <= 6 min on 2 cores,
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
sys.path.insert(0, str(REPO))
from benchmarks import results  # noqa: E402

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


def measure_once(root: Path, fidelity: str, jobs: int) -> dict:
    """One fresh build and one rebuild after a prose edit, in the scratch folder ``root``."""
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
    fresh, fresh_cpu = build(root, src, fidelity, jobs, "--no-cache", "--fresh")
    load_fresh = os.getloadavg()
    kernels = json.loads((root / "_build" / "timings.json").read_text())
    edit_prose(src / EDITED)
    rebuild, rebuild_cpu = build(root, src, fidelity, jobs)
    load_after = os.getloadavg()
    print(f"[bench] {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, fidelity "
          f"{fidelity}, {jobs} jobs, {os.cpu_count()} cores")
    print(f"[bench] fresh build (no cache, empty design cache, HTML from scratch): {fresh:.1f} s "
          f"wall, {fresh_cpu:.1f} s CPU   (goal 360 s wall at paper fidelity)")
    for stem, cpu in sorted(kernels["cpu_seconds"].items(), key=lambda kv: -kv[1]):
        print(f"[bench]   {stem}: kernel CPU {cpu:.1f} s, wall {kernels['seconds'][stem]:.1f} s")
    print(f"[bench] rebuild after a prose edit of {EDITED}: {rebuild:.1f} s wall, "
          f"{rebuild_cpu:.1f} s CPU   (goal 30 s)")
    print(f"[bench] 1-min load average before {load_before[0]:.1f}, after the fresh build "
          f"{load_fresh[0]:.1f}, after the rebuild {load_after[0]:.1f}; the wall time is "
          f"at best CPU / {jobs} and grows with the load (other processes share the "
          f"cores when it exceeds the core count)")
    return {"fresh": fresh, "fresh_cpu": fresh_cpu, "rebuild": rebuild,
            "kernels": kernels["cpu_seconds"],
            "load": [round(load_before[0], 2), round(load_fresh[0], 2), round(load_after[0], 2)]}


def summary_rows(runs: list[dict], jobs: int) -> list[dict]:
    """Median and range of each quantity over the runs."""
    import statistics

    def stat(name, values, note):
        return results.row(name, statistics.median(values), runs=len(values),
                           spread=(min(values), max(values)), note=note)

    loads = "; ".join(f"{r['load'][0]:.1f} before, {r['load'][1]:.1f} after" for r in runs)
    rows = [stat("fresh build, wall", [r["fresh"] for r in runs],
                 f"no execution cache, empty design cache, HTML from scratch, {jobs} jobs; "
                 f"goal <= 360 s at paper fidelity; 1-min load per run: {loads}"),
            stat("fresh build, CPU of all its processes", [r["fresh_cpu"] for r in runs],
                 "user + system"),
            stat("rebuild after a prose edit, wall", [r["rebuild"] for r in runs],
                 f"one sentence added to {EDITED}; goal <= 30 s")]
    stems = sorted(runs[0]["kernels"], key=lambda k: -runs[0]["kernels"][k])
    rows += [stat(f"kernel CPU, {stem}", [r["kernels"][stem] for r in runs], "")
             for stem in stems]
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", default="paper", choices=("ci", "paper"))
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--runs", type=int, default=3, help="fresh builds to take the median of")
    ap.add_argument("--root", type=Path, default=None, help="scratch folder (default: a temporary one)")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    root = (args.root or Path(tempfile.mkdtemp(prefix="saf-book-bench-"))).resolve()
    started = results.context()
    runs = [measure_once(root, args.fidelity, args.jobs) for _ in range(args.runs)]
    path = results.record("book_build.json", f"{args.fidelity} fidelity", started,
                          summary_rows(runs, args.jobs),
                          f"python tools/bench_book.py --fidelity {args.fidelity} "
                          f"--runs {args.runs}")
    print(f"[bench] results in {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
