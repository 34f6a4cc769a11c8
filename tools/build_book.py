"""Build the saf-book: papermill-execute every notebook into a staging copy, then
run ``jupyter-book build -W -n --keep-going`` on it.

Layout under ``ROOT/_build`` (ROOT is the repository unless ``--root`` says otherwise):

* ``staging/``   copy of ``_config.yml``, ``_toc.yml`` and ``book/`` with executed notebooks
  and the vendored JavaScript in ``staging/_vendor/vendor/``;
* ``records/``   one JSON file per notebook with the values it recorded
  (:mod:`saf_core.book.records`), compared against ``tests/notebook_references/`` by the tests;
* ``timings.json`` execution time of each notebook (also shown in the book);
* ``cache/``     executed notebooks and their records, keyed by what decides their outputs
  (see :func:`cache_key`); a rebuild re-executes only notebooks whose key changed;
* ``html/``      the built book: open ``html/index.html``.

Rebuilds are incremental: staged files are rewritten only when their content changes, so
Sphinx re-reads only the pages whose text or outputs changed (``--fresh`` starts over).

Usage::

    python tools/build_book.py [--fidelity ci|paper] [--root DIR] [--jobs N] [--no-html]
                               [--no-cache] [--fresh]
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import resource
import shutil
import subprocess
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BOOK_FILES = ("_config.yml", "_toc.yml")
#: Vendored browser code: (file inside node_modules, name served in the book's vendor/).
VENDOR = (
    ("requirejs/require.js", "require.min.js"),
    ("@jupyter-widgets/html-manager/dist/embed-amd.js", "embed-amd.js"),
)
#: Font files the widget manager's CSS refers to, shipped next to it.
VENDOR_FONT_DIR = "@jupyter-widgets/html-manager/dist"
FIDELITIES = ("ci", "paper")
#: Notebooks that summarise the others' records, executed after all of them.
SUMMARY_NOTEBOOKS = ("reproduction_status",)
KERNEL = "python3"  # the venv's own kernelspec; jupyter_client runs it with sys.executable


def log(msg: str) -> None:
    print(f"[book] {msg}", flush=True)


def ensure_node_modules() -> Path:
    """Install the pinned npm packages (package-lock.json) if they are missing."""
    modules = REPO / "node_modules"
    if not all((modules / src).exists() for src, _ in VENDOR):
        log("npm ci (vendored JavaScript for the static widgets)")
        subprocess.run(["npm", "ci", "--no-audit", "--no-fund", "--loglevel=error"],
                       cwd=REPO, check=True)
    return modules


def write_if_changed(path: Path, data: bytes) -> bool:
    """Write ``data`` unless ``path`` already holds it (its mtime then stays, and Sphinx
    does not re-read it).  Returns whether the file was written."""
    if path.exists() and path.read_bytes() == data:
        return False
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)
    return True


def stage(root: Path, fresh: bool = False, source: Path = REPO) -> Path:
    """Staging copy of the book sources plus vendored JavaScript.

    Files whose content did not change keep their modification time; files no longer in
    the sources (``source``: the folder with _config.yml, _toc.yml and book/) are removed.
    Executed notebooks are written later (:func:`execute_all`); a notebook's source is
    staged next to the staging folder (:func:`source_copy`).
    """
    staging = root / "_build" / "staging"
    if fresh and staging.exists():
        shutil.rmtree(staging)
    staging.mkdir(parents=True, exist_ok=True)
    wanted: dict[Path, bytes] = {}
    for name in BOOK_FILES:
        wanted[staging / name] = (source / name).read_bytes()
    for src in sorted((source / "book").rglob("*")):
        rel = src.relative_to(source)
        if src.is_dir() or {".ipynb_checkpoints", "__pycache__"} & set(rel.parts):
            continue
        wanted[staging / rel] = src.read_bytes()
        if rel == PERFORMANCE_PAGE:
            wanted[staging / rel] = performance_page(src.read_text()).encode()
    modules = ensure_node_modules()
    vendor = staging / "_vendor" / "vendor"
    for src, dst in VENDOR:
        wanted[vendor / dst] = (modules / src).read_bytes()
    wanted[vendor / "widgets-assets-path.js"] = (REPO / "tools" / "widgets-assets-path.js").read_bytes()
    ext_dir = REPO / "tools" / "sphinx_ext"
    for ext in sorted(ext_dir.rglob("*")):
        if ext.is_file() and "__pycache__" not in ext.parts:
            wanted[staging / "_ext" / ext.relative_to(ext_dir)] = ext.read_bytes()
    for font in (modules / VENDOR_FONT_DIR).iterdir():
        if font.suffix in {".woff", ".woff2", ".ttf", ".eot", ".svg"}:
            wanted[vendor / font.name] = font.read_bytes()
    # A notebook (and the timings page) is staged twice: its source (the cache key reads
    # it) and the page Sphinx reads, written by execute_all (write_timings_page) once
    # executed.  Only the source is written here.
    pages = {path for path in wanted if path.suffix == ".ipynb" or path.name == "execution_times.md"}
    for path, data in wanted.items():
        if path in pages:
            write_if_changed(source_copy(staging, path), data)
        else:
            write_if_changed(path, data)
    keep = set(wanted)
    for old in [p for p in staging.rglob("*") if p.is_file()]:
        if old not in keep:
            old.unlink()
    return staging


# ---------------------------------------------------------------------------------------
# The Performance page: the committed benchmark results (benchmarks/results/), rendered
# ---------------------------------------------------------------------------------------
PERFORMANCE_PAGE = Path("book") / "performance.md"
RESULTS_DIR = REPO / "benchmarks" / "results"
_UNITS = ((1.0, "s"), (1e-3, "ms"), (1e-6, "µs"))


def _quantity(value, unit: str) -> str:
    if value is None:
        return "–"
    if unit == "s":
        for scale, name in _UNITS:
            if abs(value) >= scale or name == "µs":
                return f"{value / scale:.3g} {name}"
    return f"{value:.3g} {unit}" if unit else f"{value:.3g}"


def _spread(row: dict) -> str:
    """The range of the runs; for a scaling row (2 workers against 1), of the ratios."""
    lo_hi = row.get("spread")
    if not lo_hi or None in lo_hi:
        return ""
    if row["name"].endswith("vs 1"):
        return f" (ratio {lo_hi[0]:.2f}–{lo_hi[1]:.2f})"
    return f" ({_quantity(lo_hi[0], row['unit'])} – {_quantity(lo_hi[1], row['unit'])})"


def _conditions(entry: dict) -> str:
    m = entry.get("machine", {})
    load = f"{entry['load_start'][0]:.1f} at the start, {entry['load_end'][0]:.1f} at the end"
    return (f"{entry['date']}, commit `{entry['commit']}`, {m.get('cores')} cores "
            f"({m.get('cpu') or m.get('system')}), Python {m.get('python')}; 1-min load "
            f"average {load}")


def performance_tables(results_dir: Path = RESULTS_DIR) -> str:
    """Markdown: one table per benchmark module of the committed results files."""
    import json

    parts = []
    for file, title in (("book_build.json", "Book build (`make bench-book`)"),
                        ("latest.json", "Benchmarks (`make bench`)")):
        path = results_dir / file
        if not path.exists():
            parts.append(f"## {title}\n\nNo results committed yet: run the command.\n")
            continue
        parts.append(f"## {title}\n")
        for key, entry in json.loads(path.read_text())["modules"].items():
            lines = [f"### `{key}`\n", f"Measured {_conditions(entry)}. "
                     f"Command: `{entry['command']}`.\n",
                     "| what | measured (median, range) | runs | baseline | ratio | notes |",
                     "|---|---|---:|---|---:|---|"]
            for row in entry["rows"]:
                ratio = "–" if row.get("ratio") is None else f"{row['ratio']:.3g}"
                note = row.get("note", "").replace("|", "/").strip()
                lines.append(f"| {row['name']} | {_quantity(row['value'], row['unit'])}"
                             f"{_spread(row)} | {row.get('runs', 1)} | "
                             f"{_quantity(row.get('baseline'), row['unit'])} | {ratio} | {note} |")
            parts.append("\n".join(lines) + "\n")
    return "\n".join(parts)


def performance_page(text: str, results_dir: Path = RESULTS_DIR) -> str:
    """The Performance page's source with its placeholder replaced by the tables."""
    if "<!-- PERFORMANCE -->" not in text:
        raise SystemExit(f"{PERFORMANCE_PAGE} lacks the <!-- PERFORMANCE --> placeholder")
    return text.replace("<!-- PERFORMANCE -->", performance_tables(results_dir))


def source_copy(staging: Path, page: Path) -> Path:
    """Where the unexecuted source of the staged notebook ``page`` is kept (outside the
    staging folder, which Sphinx reads)."""
    return staging.parent / "sources" / page.relative_to(staging)


# ---------------------------------------------------------------------------------------
# Execution cache
# ---------------------------------------------------------------------------------------
#: Bump to invalidate every cache entry (e.g. when the merging of outputs changes).
CACHE_VERSION = "1"


def _digest(*parts) -> str:
    h = hashlib.sha256()
    for part in parts:
        h.update(part if isinstance(part, bytes) else str(part).encode())
        h.update(b"\0")
    return h.hexdigest()


def environment_fingerprint() -> str:
    """The pinned environment: constraints.txt, pyproject.toml, Python and platform."""
    return _digest((REPO / "constraints.txt").read_bytes(), (REPO / "pyproject.toml").read_bytes(),
                   sys.version, platform.machine(), platform.system())


def package_fingerprint(package: Path | None = None) -> str:
    """Every file of ``saf_core`` (path and content): its code and any data it reads."""
    package = package or REPO / "saf_core"
    files = sorted(p for p in package.rglob("*") if p.is_file() and "__pycache__" not in p.parts)
    return _digest(*[part for f in files for part in (f.relative_to(package).as_posix(), f.read_bytes())])


def code_fingerprint(notebook: Path) -> str:
    """The code cells of a notebook and its kernel: prose and cell tags do not change
    what a notebook computes, so editing them does not re-execute it."""
    import nbformat

    nb = nbformat.read(notebook, as_version=4)
    code = [c.source for c in nb.cells if c.cell_type == "code"]
    return _digest(KERNEL, *code)


def cache_key(notebook: Path, fidelity: str, *, env: str, package: str, inputs: str = "") -> str:
    """Key of an executed notebook: its code, the ``saf_core`` source, the fidelity, the
    pinned environment and (for summary pages) the records they read."""
    return _digest(CACHE_VERSION, code_fingerprint(notebook), package, fidelity, env, inputs)[:32]


def merge_outputs(fresh: Path, executed: Path, out: Path) -> None:
    """Write to ``out`` the notebook ``fresh`` carrying the outputs of ``executed``.

    ``executed`` is an earlier papermill run of a notebook with the same code cells (the
    cache key guarantees it); its outputs, papermill's injected parameters cell and its
    notebook metadata (the widget state lives there) are moved onto ``fresh``'s prose.
    """
    import nbformat

    new = nbformat.read(fresh, as_version=4)
    old = nbformat.read(executed, as_version=4)
    injected = [c for c in old.cells if "injected-parameters" in c.metadata.get("tags", [])]
    old_code = [c for c in old.cells if c.cell_type == "code" and c not in injected]
    new_code = [c for c in new.cells if c.cell_type == "code"]
    if [c.source for c in old_code] != [c.source for c in new_code]:
        raise RuntimeError(f"cache entry {executed} does not match {fresh}")
    for n, o in zip(new_code, old_code):
        n.outputs, n.execution_count = o.outputs, o.execution_count
    if injected:
        at = next((i for i, c in enumerate(new.cells) if "parameters" in c.metadata.get("tags", [])), -1)
        new.cells.insert(at + 1, injected[0])
    new.metadata = old.metadata
    nbformat.write(new, out)


class ExecutionCache:
    """Executed notebooks, records and timings under ``<directory>/<stem>/<key>.*``, one
    entry per notebook (a new key replaces the old one).  The build keeps one directory
    per fidelity, so switching between ``ci`` and ``paper`` re-executes nothing twice."""

    def __init__(self, directory: Path, enabled: bool = True):
        self.directory = directory
        self.enabled = enabled

    def _files(self, stem: str, key: str) -> tuple[Path, Path, Path]:
        base = self.directory / stem / key
        return base.with_suffix(".ipynb"), base.with_suffix(".records.json"), base.with_suffix(".json")

    def get(self, stem: str, key: str, *, fresh: bool = False):
        """(executed notebook, records file or None, seconds), or None on a miss.  A
        disabled cache misses, except for an entry ``fresh`` from this build."""
        nb, records, meta = self._files(stem, key)
        if not ((self.enabled or fresh) and nb.exists() and meta.exists()):
            return None
        seconds = json.loads(meta.read_text())["seconds"]
        return nb, (records if records.exists() else None), seconds

    def put(self, stem: str, key: str, executed: Path, records: Path, seconds: float) -> None:
        nb, rec, meta = self._files(stem, key)
        if nb.parent.exists():
            shutil.rmtree(nb.parent)
        nb.parent.mkdir(parents=True)
        shutil.copy2(executed, nb)
        if records.exists():
            shutil.copy2(records, rec)
        meta.write_text(json.dumps({"seconds": seconds}))

    def last_seconds(self, stem: str) -> float:
        """Execution time of the entry kept for ``stem`` (whatever its key), to schedule
        the longest notebooks first."""
        metas = [m for m in (self.directory / stem).glob("*.json") if not m.name.endswith(".records.json")]
        return json.loads(metas[0].read_text())["seconds"] if metas else 0.0


#: Order of a fresh build (no cache entry for some notebook): the kernel CPU seconds of
#: each notebook in the last ``make bench-book`` (``benchmarks/results/book_build.json``,
#: paper fidelity), else this order.  Only the order matters: the longest start first,
#: so that the last notebook to finish is a short one.  Unlisted notebooks count as short.
FALLBACK_ORDER = ("07_beyond", "04_three_dof", "05_heaviside_4dof", "09_exact_orbits",
                  "03_two_dof", "06_appendices", "08_near_resonance", "02_sdof_sign",
                  "01_overview")


def expected_cpu_seconds(results: Path = REPO / "benchmarks" / "results" / "book_build.json"
                         ) -> dict[str, float]:
    """Kernel CPU seconds per notebook from the last paper-fidelity build benchmark, or
    :data:`FALLBACK_ORDER` as descending pseudo-costs when that file or a row is missing."""
    prefix, measured = "kernel CPU, ", {}
    try:
        rows = json.loads(results.read_text())["modules"]["paper fidelity"]["rows"]
        measured = {r["name"][len(prefix):]: float(r["value"]) for r in rows
                    if r["name"].startswith(prefix)}
    except (OSError, KeyError, TypeError, ValueError):
        pass
    if all(stem in measured for stem in FALLBACK_ORDER):
        return measured
    return {stem: float(len(FALLBACK_ORDER) - k) for k, stem in enumerate(FALLBACK_ORDER)}


def schedule(stems, cache: ExecutionCache) -> list[str]:
    """``stems`` longest first: by the cache's last execution times when every one has
    an entry, else (a fresh build) by :func:`expected_cpu_seconds`."""
    stems = list(stems)
    last = {stem: cache.last_seconds(stem) for stem in stems}
    if all(last.values()):
        return sorted(stems, key=lambda stem: -last[stem])
    expected = expected_cpu_seconds()
    return sorted(stems, key=lambda stem: (-expected.get(stem, 0.0), -last[stem]))


def toc_files(staging: Path) -> list[str]:
    """Every ``file:``/``root:`` entry of the staged _toc.yml (without suffix)."""
    import yaml

    found: list[str] = []

    def walk(node):
        if isinstance(node, dict):
            for key in ("root", "file"):
                if isinstance(node.get(key), str):
                    found.append(node[key])
            for value in node.values():
                walk(value)
        elif isinstance(node, list):
            for value in node:
                walk(value)

    walk(yaml.safe_load((staging / "_toc.yml").read_text()))
    return found


def notebooks(staging: Path) -> list[Path]:
    """The notebooks of the table of contents, in file-name order."""
    paths = [staging / f"{name}.ipynb" for name in toc_files(staging)]
    return sorted(p for p in paths if source_copy(staging, p).exists())


def _children_cpu() -> float:
    """User + system CPU seconds of this process's finished children (the kernels)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def execute_one(args) -> tuple[str, float, float]:
    """Execute a notebook with papermill into ``out``; return (stem, seconds, CPU seconds
    of its kernel: user + sys, threads included, whatever else shares the machine)."""
    source, out, cwd, fidelity, records_dir = args
    import papermill as pm

    stem = Path(source).stem
    record_file = Path(records_dir) / f"{stem}.json"
    if record_file.exists():
        record_file.unlink()
    os.environ["SAF_BOOK_RECORDS"] = str(record_file)
    os.environ["SAF_BOOK_RECORDS_DIR"] = str(records_dir)
    start, cpu = time.perf_counter(), _children_cpu()
    pm.execute_notebook(str(source), str(out), parameters={"FIDELITY": fidelity},
                        kernel_name=KERNEL, cwd=str(cwd), progress_bar=False,
                        log_output=False, request_save_on_cell_execute=False)
    return stem, time.perf_counter() - start, _children_cpu() - cpu


def finish_notebook(path: Path, seconds: float, fidelity: str):
    """The notebook at ``path`` with the parameters cells (the notebook's and papermill's
    injected one) hidden and a footer giving the execution time."""
    import nbformat

    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:  # the page states its fidelity in words, not as code
        tags = cell.metadata.setdefault("tags", [])
        if {"injected-parameters", "parameters"} & set(tags) and "remove-cell" not in tags:
            tags.append("remove-cell")
    footer = nbformat.v4.new_markdown_cell(
        f"```{{note}}\nThis page was executed by papermill at fidelity `{fidelity}` "
        f"in {seconds:.1f} s (see [execution times](execution_times.md)).\n```")
    footer.metadata["tags"] = ["execution-time"]
    footer.id = "execution-time"
    nb.cells.append(footer)
    return nb


def write_timings_page(staging: Path, timings: dict[str, float], fidelity: str) -> None:
    """Fill the execution-times page (its staged source) with the table of timings."""
    page = staging / "book" / "execution_times.md"
    rows = "\n".join(f"| [{name}]({name}.ipynb) | {sec:.1f} |" for name, sec in sorted(timings.items()))
    table = (f"Fidelity: `{fidelity}`; total {sum(timings.values()):.1f} s of notebook execution.\n\n"
             "| notebook | seconds |\n|---|---:|\n" + rows + "\n")
    text = source_copy(staging, page).read_text()
    if "<!-- TIMINGS -->" not in text:
        raise SystemExit(f"{page} lacks the <!-- TIMINGS --> placeholder")
    write_if_changed(page, text.replace("<!-- TIMINGS -->", table).encode())


def records_digest(records_dir: Path, stems) -> str:
    """Content of the records the summary pages read."""
    files = [records_dir / f"{stem}.json" for stem in sorted(stems)]
    return _digest(*[f.read_bytes() if f.exists() else b"-" for f in files])


def execute_all(staging: Path, root: Path, fidelity: str, jobs: int, use_cache: bool = True) -> dict:
    """Execute (or take from the cache) every notebook; returns a report per notebook:
    ``{stem: {"seconds": s, "cached": bool, "cpu": c}}`` where ``seconds`` is the execution
    time and ``cpu`` the kernel's CPU seconds (None for a notebook taken from the cache)."""
    import nbformat

    records_dir = root / "_build" / "records"
    records_dir.mkdir(parents=True, exist_ok=True)
    work = root / "_build" / "executed"
    work.mkdir(parents=True, exist_ok=True)
    for old in records_dir.glob("*.json"):  # none is left over from an earlier build
        old.unlink()
    cache = ExecutionCache(root / "_build" / "cache" / fidelity, enabled=use_cache)
    # The data the chapters read (the committed simulated maps) decide outputs like code.
    env = environment_fingerprint()
    package = _digest(package_fingerprint(), package_fingerprint(REPO / "book" / "data"))
    pages = notebooks(staging)
    report: dict[str, dict] = {}
    chapters = [p for p in pages if p.stem not in SUMMARY_NOTEBOOKS]
    summaries = [p for p in pages if p.stem in SUMMARY_NOTEBOOKS]
    # Worker processes keep the SAF_BOOK_RECORDS variable per notebook; the summaries
    # read the chapters' records, so they run once those are complete.
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        for batch in (chapters, summaries):
            inputs = records_digest(records_dir, [c.stem for c in chapters]) if batch is summaries else ""
            keys = {p.stem: cache_key(source_copy(staging, p), fidelity, env=env, package=package,
                                      inputs=inputs) for p in batch}
            misses = [p for p in batch if cache.get(p.stem, keys[p.stem]) is None]
            order = schedule([p.stem for p in misses], cache)  # longest first
            misses.sort(key=lambda p: order.index(p.stem))
            todo = [(str(source_copy(staging, p)), str(work / p.name), str(p.parent), fidelity,
                     str(records_dir)) for p in misses]
            cpu = {}
            for stem, seconds, cpu[stem] in pool.map(execute_one, todo):
                log(f"executed {stem} in {seconds:.1f} s (kernel CPU {cpu[stem]:.1f} s)")
                cache.put(stem, keys[stem], work / f"{stem}.ipynb", records_dir / f"{stem}.json", seconds)
            for p in batch:
                cached = p not in misses
                executed, records, seconds = cache.get(p.stem, keys[p.stem], fresh=not cached)
                if cached:
                    log(f"cached   {p.stem} (executed in {seconds:.1f} s)")
                    if records is not None:
                        shutil.copy2(records, records_dir / f"{p.stem}.json")
                merged = work / f"{p.stem}.merged.ipynb"
                merge_outputs(source_copy(staging, p), executed, merged)
                nb = finish_notebook(merged, seconds, fidelity)
                write_if_changed(p, nbformat.writes(nb).encode())
                report[p.stem] = {"seconds": seconds, "cached": cached, "cpu": cpu.get(p.stem)}
    (root / "_build" / "timings.json").write_text(json.dumps(
        {"fidelity": fidelity, "seconds": {k: v["seconds"] for k, v in report.items()},
         "cpu_seconds": {k: v["cpu"] for k, v in report.items() if v["cpu"] is not None},
         "cached": sorted(k for k, v in report.items() if v["cached"])}, indent=1, sort_keys=True))
    return report


def build_html(staging: Path, root: Path) -> None:
    jb = Path(sys.executable).with_name("jupyter-book")
    cmd = [str(jb), "build", str(staging), "--path-output", str(root),
           "--builder", "html", "-W", "-n", "--keep-going"]
    log(" ".join(cmd))
    subprocess.run(cmd, check=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", default=os.environ.get("FIDELITY", "ci"), choices=FIDELITIES)
    ap.add_argument("--root", type=Path, default=REPO,
                    help="where _build/ goes (default: the repository)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                    help="notebooks executed in parallel (default: the number of cores)")
    ap.add_argument("--no-html", action="store_true", help="execute only, skip jupyter-book")
    ap.add_argument("--no-cache", action="store_true", help="re-execute every notebook")
    ap.add_argument("--source", type=Path, default=REPO,
                    help="folder holding _config.yml, _toc.yml and book/ (default: the repository)")
    ap.add_argument("--fresh", action="store_true",
                    help="start from an empty staging folder and HTML (the cache is kept)")
    args = ap.parse_args(argv)
    root = args.root.resolve()
    t0 = time.perf_counter()
    staging = stage(root, fresh=args.fresh, source=args.source.resolve())
    report = execute_all(staging, root, args.fidelity, args.jobs, use_cache=not args.no_cache)
    write_timings_page(staging, {k: v["seconds"] for k, v in report.items()}, args.fidelity)
    t_exec = time.perf_counter() - t0
    if not args.no_html:
        html = root / "_build" / "html"
        # Sphinx's incremental build follows the pages, not the theme side: when the
        # configuration, the extension (its CSS) or the vendored JavaScript change, the
        # HTML is built from scratch.
        layout_file = root / "_build" / "html-layout.sha256"
        layout = _digest(*[p.read_bytes() for p in sorted(staging.rglob("*"))
                           if p.is_file() and (p.suffix in {".yml"} or {"_ext", "_vendor"} & set(p.parts))])
        if args.fresh or not layout_file.exists() or layout_file.read_text() != layout:
            for old in (html, root / "_build" / ".doctrees"):
                if old.exists():
                    shutil.rmtree(old)
        build_html(staging, root)
        layout_file.write_text(layout)
        log(f"open {html / 'index.html'}")
    total = time.perf_counter() - t0
    executed = sorted(k for k, v in report.items() if not v["cached"])
    cpu = sum(v["cpu"] for v in report.values() if v["cpu"] is not None)
    log(f"report: fidelity {args.fidelity}, {len(executed)} of {len(report)} notebooks executed "
        f"({', '.join(executed) or 'none'}), {args.jobs} in parallel; execution stage "
        f"{t_exec:.1f} s (kernels' CPU {cpu:.1f} s), HTML {total - t_exec:.1f} s, "
        f"total {total:.1f} s; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
