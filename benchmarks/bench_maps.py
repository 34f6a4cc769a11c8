"""Simulated stability maps: throughput of the per-cell basin studies.

Rows (``python -m benchmarks bench_maps``):

* a 4 x 4 sign-forcing grid with 200 initial conditions per cell (3200 simulations
  plus the classification's probes) on 2 worker processes, designs first computed
  (cold disk cache), then the same grid again with the designs from the disk cache;
  both extrapolated linearly to the 30 x 30 target (180,000 simulations).  Goal:
  <= 10 min on 2 cores.  Read with the control row of ``bench_simulate``.
* the ci coarse grid (``make maps MAPS=ci``: 2 x 2 cells per plane, 40 ICs) with cold
  designs.  Goal: <= 30 s.
"""
from __future__ import annotations

import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor

from saf_core.simulated_maps import MapSettings, simulated_map

TARGET_CELLS = 900


def _timed(settings, workers):
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        simulated_map(settings, executor=pool, progress=False)
    return time.perf_counter() - t0


def run():
    rows = []
    old = os.environ.get("SAF_CACHE_DIR")
    try:
        with tempfile.TemporaryDirectory() as cache:
            os.environ["SAF_CACHE_DIR"] = cache       # inherited by the worker processes
            settings = MapSettings.for_plane("sign", n_cells=4, n_ics=200)
            cells = settings.n_cells**2
            cold = _timed(settings, 2)
            warm = _timed(settings, 2)
            rows.append(dict(
                name="map 4x4 sign, 200 ICs/cell, 2 workers", value=warm, baseline=cold,
                ratio=cold / warm,
                note=(f"designs computed: {cold:.1f} s ({cold / cells:.2f} s/cell -> 30x30 "
                      f"~{cold / cells * TARGET_CELLS / 60:.0f} min); designs cached: {warm:.1f} s "
                      f"({warm / cells:.2f} s/cell -> 30x30 ~{warm / cells * TARGET_CELLS / 60:.1f}"
                      " min) (goal <= 10 min)")))
        with tempfile.TemporaryDirectory() as cache:
            os.environ["SAF_CACHE_DIR"] = cache
            t0 = time.perf_counter()
            for plane in ("sign", "heaviside"):
                s = MapSettings.for_plane(plane, n_cells=2, n_ics=40)
                with ProcessPoolExecutor(max_workers=2) as pool:
                    simulated_map(s, executor=pool, progress=False)
            ci = time.perf_counter() - t0
            rows.append(dict(name="map ci coarse grid (2x2 per plane, 40 ICs)", value=ci,
                             baseline=float("nan"), ratio=float("nan"),
                             note=f"{ci:.1f} s with designs computed, 2 workers (goal <= 30 s)"))
    finally:
        if old is None:
            os.environ.pop("SAF_CACHE_DIR", None)
        else:
            os.environ["SAF_CACHE_DIR"] = old
    return rows


if __name__ == "__main__":
    for row in run():
        print(f"{row['name']:<48} {row['note']}")
