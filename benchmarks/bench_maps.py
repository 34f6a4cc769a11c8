"""Simulated stability maps: what a 30 x 30 x 200 map costs, designs and simulation apart.

Rows (``python -m benchmarks bench_maps``), every one measured in this run:

* **design part**: the chains of a sample of cells of the 30 x 30 sign grid (every
  ``STRIDE``-th cell), designed with an empty disk cache on 2 worker processes, against
  the same designs on 1 worker (baseline);
* **simulation part**: the basin studies and classification of the same cells (200
  initial conditions each, designs now cached), 2 workers against 1;
* the **ci coarse grid** of each plane (``coarse_map``, computed in-process as the
  chapters do at ``FIDELITY=ci``), designs computed.

Each row gives wall time, CPU time (user + system of this process and its finished
worker processes) and the load average, and extrapolates the 2-worker time linearly to
the 900 cells of the 30 x 30 target (goal <= 10 min on 2 cores, both parts together; ci
goal <= 30 s).  Wall times on a shared machine follow the load; CPU time does not.
"""
from __future__ import annotations

import os
import resource
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

from saf_core import MapSettings, simulated_map
from saf_core.studies.simulated_maps import CI_GRID, coarse_map

TARGET_CELLS = 900
#: Every STRIDE-th cell of the 30 x 30 grid (row-major; 97 is prime to 30, so the 10
#: cells spread over rows and columns).
STRIDE = 97


def _cpu() -> float:
    own, kids = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _timed(fn):
    load = os.getloadavg()[0]
    wall, cpu = time.perf_counter(), _cpu()
    fn()
    return time.perf_counter() - wall, _cpu() - cpu, (load + os.getloadavg()[0]) / 2


def _design_all(points, builder, workers):
    with ProcessPoolExecutor(max_workers=workers) as pool:
        list(pool.map(_design_one, [builder] * len(points), points))


def _design_one(builder, point):
    try:
        builder(point)
    except ValueError:      # an unreachable cell costs its search too
        pass


def _studies(settings, points, workers):
    from saf_core import sweep

    with ProcessPoolExecutor(max_workers=workers) as pool:
        sweep(points, settings.builder(), settings.study(), names=settings.names,
              executor=pool, store=None, progress=False)


def _row(name, two, one, cells):
    (w2, c2, l2), (w1, c1, l1) = two, one
    per = w2 / cells * TARGET_CELLS / 60
    return dict(name=name, value=w2, baseline=w1, ratio=w1 / w2,
                note=(f"{cells} cells: 2 workers {w2:.1f} s wall / {c2:.1f} s CPU (load {l2:.1f}), "
                      f"1 worker {w1:.1f} s / {c1:.1f} s CPU (load {l1:.1f}); "
                      f"30x30 at 2 workers ~{per:.1f} min wall, "
                      f"{c2 / cells * TARGET_CELLS / 60:.1f} CPU-min"))


def run():
    rows = []
    old = os.environ.get("SAF_CACHE_DIR")
    settings = MapSettings.for_plane("sign", n_cells=30, n_ics=200)
    points = settings.points()[::STRIDE]
    try:
        with tempfile.TemporaryDirectory() as cold1, tempfile.TemporaryDirectory() as cold2:
            os.environ["SAF_CACHE_DIR"] = cold1      # inherited by the worker processes
            one = _timed(lambda: _design_all(points, settings.builder(), 1))
            os.environ["SAF_CACHE_DIR"] = cold2
            two = _timed(lambda: _design_all(points, settings.builder(), 2))
            rows.append(_row("map 30x30 sign: design part (sample)", two, one, len(points)))
            # designs now in cold2: the studies alone
            one = _timed(lambda: _studies(settings, points, 1))
            two = _timed(lambda: _studies(settings, points, 2))
            rows.append(_row("map 30x30 sign: simulation part (sample, 200 ICs)", two, one,
                             len(points)))
        for plane in ("sign", "heaviside"):
            with tempfile.TemporaryDirectory() as cold:
                os.environ["SAF_CACHE_DIR"] = cold
                wall, cpu, load = _timed(lambda: coarse_map(plane))
            cells = CI_GRID[plane]["n_cells"]
            rows.append(dict(name=f"map ci coarse grid ({plane}, {cells}x{cells})", value=wall,
                             baseline=float("nan"), ratio=float("nan"),
                             note=(f"{wall:.1f} s wall / {cpu:.1f} s CPU (load {load:.1f}), "
                                   "designs computed, in-process (goal <= 30 s)")))
    finally:
        if old is None:
            os.environ.pop("SAF_CACHE_DIR", None)
        else:
            os.environ["SAF_CACHE_DIR"] = old
    return rows


if __name__ == "__main__":
    for row in run():
        print(f"{row['name']:<52} {row['note']}")
