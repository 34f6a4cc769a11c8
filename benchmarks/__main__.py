"""Run every benchmark module (or those named), print one table of ratios against
same-run baselines, and record the rows in benchmarks/results/latest.json."""
from __future__ import annotations

import importlib
import pkgutil
import sys

import benchmarks
from benchmarks import results


def main(argv: list[str]) -> int:
    wanted = set(argv)
    rows = []
    for info in sorted(pkgutil.iter_modules(benchmarks.__path__), key=lambda m: m.name):
        if not info.name.startswith("bench_") or (wanted and info.name not in wanted):
            continue
        module = importlib.import_module(f"benchmarks.{info.name}")
        print(f"== {info.name}", flush=True)
        started = results.context()
        module_rows = []
        for row in module.run():
            module_rows.append(row)
            print(f"  {row['name']:<48} {row['note']}", flush=True)
        path = results.record("latest.json", info.name, started, module_rows,
                              f"python -m benchmarks {info.name}")
        rows += module_rows
    print(f"{len(rows)} benchmark rows; results in {path if rows else 'none'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
