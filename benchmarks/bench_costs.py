"""Per-call costs a notebook user feels, each before/after in the same run.

Rows (``python -m benchmarks bench_costs``):

* ``simulate`` overhead outside the kernel: a call over a tiny time span, with the
  switched system reused per (chain, forcing) against rebuilding it at every call
  (the previous behaviour, restored for the measurement); and the share of a
  1000-time-unit 2-DOF run that the reuse saves.
* first basin result in a fresh process: with an empty numba cache (compilation)
  against the same after ``tools/warm_cache.py`` (what ``make install`` runs).
* ``design_for_q`` in a fresh process: a new design against a hit of the disk cache.
"""
from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import saf_core as saf
from saf_core.simulation import switched as _switched

REPO = Path(__file__).resolve().parents[1]
_simulate_module = sys.modules["saf_core.simulation.simulate"]


def _per_call(fn, n, repeat=5):
    """Median over ``repeat`` rounds of the mean time per call in a round of ``n`` calls."""
    rounds = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        rounds.append((time.perf_counter() - t0) / n)
    return float(np.median(rounds))


def _overhead_rows():
    ch = saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02)
    rows = []
    for forcing in (saf.SignForcing(0.02), saf.HeavisideForcing(0.05, 0.03)):
        def short():
            saf.simulate(ch, forcing, [0.1, 0.05], [0.0, 0.2], (0.0, 1e-3))

        def long():
            saf.simulate(ch, forcing, [0.1, 0.05], [0.0, 0.2], (0.0, 1000.0))
        short()
        reused_short, reused_long = _per_call(short, 300), _per_call(long, 20)
        _simulate_module.switched_system = _switched.build_switched_system
        try:
            rebuilt_short, rebuilt_long = _per_call(short, 300), _per_call(long, 20)
        finally:
            _simulate_module.switched_system = _switched.switched_system
        name = type(forcing).__name__.replace("Forcing", "")
        rows.append(dict(
            name=f"simulate overhead, {name}, system reused vs rebuilt", value=reused_short,
            baseline=rebuilt_short, ratio=rebuilt_short / reused_short,
            note=(f"tiny span {reused_short * 1e6:.0f} us vs {rebuilt_short * 1e6:.0f} us per "
                  f"call; 2-DOF 1000 time units {reused_long * 1e3:.2f} ms vs "
                  f"{rebuilt_long * 1e3:.2f} ms ({1 - reused_long / rebuilt_long:.0%} saved)")))
    return rows


_FIRST_BASIN = """
import time
t0 = time.perf_counter()
import saf_core as saf
ch = saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02)
saf.basin_fractions(ch, saf.SignForcing(0.02), n_ics=40, progress=False)
print(time.perf_counter() - t0)
"""
_FIRST_DESIGN = """
import time
import saf_core as saf
t0 = time.perf_counter()
saf.design_for_q([1.14, 1.19], beta=0.02)
print(time.perf_counter() - t0)
"""


def _run(code, **env):
    full = dict(os.environ, PYTHONPATH=str(REPO), **env)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=full, timeout=900, check=True, cwd=REPO)
    return float(out.stdout.split()[-1])


def _first_call_row():
    with tempfile.TemporaryDirectory() as numba_cache:
        cold = _run(_FIRST_BASIN, NUMBA_CACHE_DIR=numba_cache)
        # the cold run filled the cache; start again from empty for make install's warm-up
        for p in Path(numba_cache).rglob("*"):
            if p.is_file():
                p.unlink()
        full = dict(os.environ, PYTHONPATH=str(REPO), NUMBA_CACHE_DIR=numba_cache)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, str(REPO / "tools" / "warm_cache.py")], env=full,
                       capture_output=True, check=True, timeout=900, cwd=REPO)
        warm_up = time.perf_counter() - t0
        warm = _run(_FIRST_BASIN, NUMBA_CACHE_DIR=numba_cache)
    return dict(name="first basin result, fresh process, cold vs warmed", value=warm,
                baseline=cold, ratio=cold / warm,
                note=(f"{cold:.1f} s with an empty numba cache, {warm:.1f} s after "
                      f"tools/warm_cache.py ({warm_up:.1f} s, run by make install); "
                      "import + 40-IC 2-DOF basin study"))


def _design_row():
    with tempfile.TemporaryDirectory() as cache:
        cold = _run(_FIRST_DESIGN, SAF_CACHE_DIR=cache)
        hit = _run(_FIRST_DESIGN, SAF_CACHE_DIR=cache)
    return dict(name="design_for_q, fresh process, new vs disk cache", value=hit,
                baseline=cold, ratio=cold / hit,
                note=f"{cold:.2f} s designed, {hit * 1e3:.1f} ms from the disk cache "
                     "(q = (1.14, 1.19))")


def run():
    rows = _overhead_rows()
    rows.append(_first_call_row())
    rows.append(_design_row())
    return rows


if __name__ == "__main__":
    for row in run():
        print(f"{row['name']:<48} {row['note']}")
