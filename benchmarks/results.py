"""Machine-readable benchmark results, committed under ``benchmarks/results/``.

``make bench`` (``python -m benchmarks``) writes ``latest.json``; ``make bench-book``
(``tools/bench_book.py``) writes ``book_build.json``.  Each holds one entry per benchmark
module (or per build benchmark) with the conditions of its run -- date (UTC), commit,
machine, load average at start and end -- and its rows::

    {"name": ..., "value": ..., "unit": "s", "baseline": ..., "ratio": baseline/value,
     "runs": k, "spread": [lowest, highest] or null, "note": ...}

``value`` is the median of ``runs`` runs and ``spread`` their range.  Running one module
replaces only that module's entry.  The book's Performance page renders these files
(``tools/build_book.py``); nothing in the README or the book types a timing by hand.
"""
from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
REPO = RESULTS.parent.parent


def _commit() -> str:
    try:
        head = subprocess.run(["git", "rev-parse", "--short=10", "HEAD"], cwd=REPO, check=True,
                              capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=REPO, check=True, capture_output=True, text=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+edits" if dirty else "")


def machine() -> dict:
    """What the numbers depend on besides the code."""
    model = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cores": os.cpu_count(), "cpu": model or platform.processor(),
            "system": f"{platform.system()} {platform.machine()}",
            "python": platform.python_version()}


def context() -> dict:
    """Date, commit, machine and the 1/5/15-min load averages now."""
    return {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "commit": _commit(),
            "machine": machine(), "load_start": [round(v, 2) for v in os.getloadavg()]}


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "item"):          # numpy scalars
        return _clean(value.item())
    return value


def row(name, value, *, unit="s", baseline=None, runs=1, spread=None, note="", ratio=None):
    """One result row; ``ratio`` defaults to ``baseline/value``."""
    if ratio is None and baseline is not None and value:
        ratio = baseline / value
    return {"name": name, "value": value, "unit": unit, "baseline": baseline, "ratio": ratio,
            "runs": runs, "spread": list(spread) if spread is not None else None, "note": note}


def record(file: str, key: str, started: dict, rows: list[dict], command: str) -> Path:
    """Write ``rows`` under ``key`` in ``RESULTS/file`` (other keys are kept)."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / file
    data = json.loads(path.read_text()) if path.exists() else {"modules": {}}
    entry = dict(started, load_end=[round(v, 2) for v in os.getloadavg()], command=command,
                 rows=[{"unit": "s", "baseline": None, "ratio": None, "runs": 1, "spread": None,
                        **r} for r in rows])
    data["modules"][key] = _clean(entry)
    data["modules"] = dict(sorted(data["modules"].items()))
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n")
    tmp.replace(path)
    return path
