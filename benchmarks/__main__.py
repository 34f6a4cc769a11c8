"""Run every benchmark module and print one table of ratios against same-run baselines."""
from __future__ import annotations

import importlib
import pkgutil
import sys

import benchmarks


def main(argv: list[str]) -> int:
    wanted = set(argv)
    rows = []
    for info in sorted(pkgutil.iter_modules(benchmarks.__path__), key=lambda m: m.name):
        if not info.name.startswith("bench_") or (wanted and info.name not in wanted):
            continue
        module = importlib.import_module(f"benchmarks.{info.name}")
        print(f"== {info.name}", flush=True)
        for row in module.run():
            rows.append(row)
            print(f"  {row['name']:<48} {row['note']}", flush=True)
    print(f"{len(rows)} benchmark rows")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
