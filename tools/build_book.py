"""Build the saf-book: papermill-execute every notebook into a staging copy, then
run ``jupyter-book build -W -n --keep-going`` on it.

Layout under ``ROOT/_build`` (ROOT is the repository unless ``--root`` says otherwise):

* ``staging/``   copy of ``_config.yml``, ``_toc.yml`` and ``book/`` with executed notebooks
  and the vendored JavaScript in ``staging/_vendor/vendor/``;
* ``records/``   one JSON file per notebook with the values it recorded
  (:mod:`saf_core.book.records`), compared against ``tests/notebook_references/`` by the tests;
* ``timings.json`` execution time of each notebook (also shown in the book);
* ``html/``      the built book: open ``html/index.html``.

Usage::

    python tools/build_book.py [--fidelity ci|paper] [--root DIR] [--jobs N] [--no-html]
"""
from __future__ import annotations

import argparse
import json
import os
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


def stage(root: Path) -> Path:
    """Fresh staging copy of the book sources plus vendored JavaScript."""
    staging = root / "_build" / "staging"
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir(parents=True)
    for name in BOOK_FILES:
        shutil.copy2(REPO / name, staging / name)
    shutil.copytree(REPO / "book", staging / "book",
                    ignore=shutil.ignore_patterns(".ipynb_checkpoints", "__pycache__"))
    modules = ensure_node_modules()
    vendor = staging / "_vendor" / "vendor"
    vendor.mkdir(parents=True)
    for src, dst in VENDOR:
        shutil.copy2(modules / src, vendor / dst)
    shutil.copy2(REPO / "tools" / "widgets-assets-path.js", vendor / "widgets-assets-path.js")
    for font in (modules / VENDOR_FONT_DIR).iterdir():
        if font.suffix in {".woff", ".woff2", ".ttf", ".eot", ".svg"}:
            shutil.copy2(font, vendor / font.name)
    return staging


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
    return sorted(p for p in paths if p.exists())


def execute_one(args) -> tuple[str, float]:
    """Execute one staged notebook in place with papermill; return (name, seconds)."""
    path, fidelity, records_dir = args
    import papermill as pm

    path = Path(path)
    record_file = Path(records_dir) / f"{path.stem}.json"
    if record_file.exists():
        record_file.unlink()
    os.environ["SAF_BOOK_RECORDS"] = str(record_file)
    os.environ["SAF_BOOK_RECORDS_DIR"] = str(records_dir)
    start = time.perf_counter()
    pm.execute_notebook(str(path), str(path), parameters={"FIDELITY": fidelity},
                        kernel_name=KERNEL, cwd=str(path.parent), progress_bar=False,
                        log_output=False, request_save_on_cell_execute=False)
    return path.stem, time.perf_counter() - start


def finish_notebook(path: Path, seconds: float, fidelity: str) -> None:
    """Hide papermill's injected cell and add a footer with the execution time."""
    import nbformat

    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        tags = cell.metadata.setdefault("tags", [])
        if "injected-parameters" in tags and "remove-cell" not in tags:
            tags.append("remove-cell")
    footer = nbformat.v4.new_markdown_cell(
        f"```{{note}}\nThis page was executed by papermill at fidelity `{fidelity}` "
        f"in {seconds:.1f} s (see [execution times](execution_times.md)).\n```")
    footer.metadata["tags"] = ["execution-time"]
    nb.cells.append(footer)
    nbformat.write(nb, path)


def write_timings_page(staging: Path, timings: dict[str, float], fidelity: str) -> None:
    page = staging / "book" / "execution_times.md"
    rows = "\n".join(f"| [{name}]({name}.ipynb) | {sec:.1f} |" for name, sec in sorted(timings.items()))
    table = (f"Fidelity: `{fidelity}`; total {sum(timings.values()):.1f} s of notebook execution.\n\n"
             "| notebook | seconds |\n|---|---:|\n" + rows + "\n")
    text = page.read_text()
    if "<!-- TIMINGS -->" not in text:
        raise SystemExit(f"{page} lacks the <!-- TIMINGS --> placeholder")
    page.write_text(text.replace("<!-- TIMINGS -->", table))


def execute_all(staging: Path, root: Path, fidelity: str, jobs: int, only: list[str]) -> dict:
    records_dir = root / "_build" / "records"
    records_dir.mkdir(parents=True, exist_ok=True)
    if not only:  # a full build starts from no records, so none is left over from before
        for old in records_dir.glob("*.json"):
            old.unlink()
    todo = [p for p in notebooks(staging) if not only or p.stem in only]
    timings: dict[str, float] = {}
    chapters = [p for p in todo if p.stem not in SUMMARY_NOTEBOOKS]
    summaries = [p for p in todo if p.stem in SUMMARY_NOTEBOOKS]
    # Worker processes keep the SAF_BOOK_RECORDS variable per notebook; the summaries
    # read the chapters' records, so they run once those are complete.
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        for batch in (chapters, summaries):
            work = [(str(p), fidelity, str(records_dir)) for p in batch]
            for name, seconds in pool.map(execute_one, work):
                log(f"executed {name} in {seconds:.1f} s")
                timings[name] = seconds
    for p in todo:
        finish_notebook(p, timings[p.stem], fidelity)
    (root / "_build" / "timings.json").write_text(
        json.dumps({"fidelity": fidelity, "seconds": timings}, indent=1, sort_keys=True))
    return timings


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
    ap.add_argument("--jobs", type=int, default=2, help="notebooks executed in parallel")
    ap.add_argument("--only", nargs="*", default=[], help="execute only these notebooks (stems)")
    ap.add_argument("--no-html", action="store_true", help="execute only, skip jupyter-book")
    args = ap.parse_args(argv)
    root = args.root.resolve()
    t0 = time.perf_counter()
    staging = stage(root)
    timings = execute_all(staging, root, args.fidelity, args.jobs, args.only)
    write_timings_page(staging, timings, args.fidelity)
    if not args.no_html:
        html = root / "_build" / "html"
        if html.exists():
            shutil.rmtree(html)
        build_html(staging, root)
        log(f"open {html / 'index.html'}")
    log(f"done in {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
