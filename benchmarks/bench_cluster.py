"""Maps on a dask cluster: what the scheduler costs against a local process pool.

Rows (``python -m benchmarks bench_cluster``), every one measured in this run on a
cluster of this machine (``tools/loopback_cluster.py``: a ``dask scheduler`` and two
``dask worker`` processes with one thread each, on 127.0.0.1):

* **the 10 x 10 x 100 sign map** (designs cached beforehand, so both sides only
  simulate): wall time on the 2-worker cluster against a local pool of 2 processes,
  median of ``REPEATS`` runs each (alternating, so that a change of the machine's load
  hits both), spread shown; the ratio is local / cluster (below 1: the scheduler's
  overhead);
* the same map with **one cell per task** instead of the chosen batches, against the
  chosen batches: what batching saves (or costs);
* **tasks per second** the scheduler sustains: empty tasks submitted and collected as a
  sweep does, against the rate the map needs with the chosen task size.
"""
from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from unittest import mock

import saf_core.studies.cluster as cluster
from saf_core.studies.simulated_maps import MapSettings, simulated_map

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tools"))
from loopback_cluster import LoopbackCluster  # noqa: E402

#: Runs of each map and the map's cells per axis (``SAF_BENCH_CLUSTER_REPEATS`` and
#: ``SAF_BENCH_CLUSTER_CELLS`` make a shorter run when the machine is busy; the rows say
#: what they measured).
REPEATS = int(os.environ.get("SAF_BENCH_CLUSTER_REPEATS", 3))
EMPTY_TASKS = 400
CELLS = int(os.environ.get("SAF_BENCH_CLUSTER_CELLS", 10))
SETTINGS = MapSettings.for_plane("sign", n_cells=CELLS, n_ics=100)


def _map_seconds(folder: Path, client=None) -> float:
    """One map into a new store: on ``client``'s cluster, or the sweep's own pool of 2."""
    store = folder / f"map{time.monotonic_ns()}.parquet"
    start = time.perf_counter()
    simulated_map(SETTINGS, store, executor=client, n_workers=None if client else 2,
                  progress=False)
    return time.perf_counter() - start


def _timing(values) -> dict:
    return {"value": statistics.median(values), "runs": len(values),
            "spread": [min(values), max(values)]}


def _tasks_per_second(client) -> float:
    from distributed import as_completed

    start = time.perf_counter()
    # a builtin: the workers unpickle it by name (this module is not on their path)
    futures = [client.submit(abs, -i, pure=False) for i in range(EMPTY_TASKS)]
    for fut in as_completed(futures, loop=client.loop):
        fut.result()
    return EMPTY_TASKS / (time.perf_counter() - start)


def run():
    with tempfile.TemporaryDirectory() as tmp, \
            mock.patch.dict(os.environ, {"SAF_CACHE_DIR": str(Path(tmp) / "designs")}):
        folder = Path(tmp)           # the design cache is inherited by every worker
        _map_seconds(folder)                                  # designs into the cache
        cluster_dir = folder / "cluster"
        cluster_dir.mkdir()
        started = time.perf_counter()
        with LoopbackCluster(cluster_dir, n_workers=2) as loopback:
            with cluster.connect_scheduler(loopback.address, timeout=60) as client:
                return _compare(folder, client, time.perf_counter() - started)


def _compare(folder, client, ready):
    local, remote, single = [], [], []
    load = os.getloadavg()[0]
    for _ in range(REPEATS):
        local.append(_map_seconds(folder))
        remote.append(_map_seconds(folder, client))
    size = cluster.points_per_task(len(SETTINGS.points()), 2, SETTINGS.n_ics)
    tasks = -(-len(SETTINGS.points()) // size)
    saved = cluster.TASKS_PER_WORKER
    cluster.TASKS_PER_WORKER = len(SETTINGS.points())        # one cell per task
    try:
        for _ in range(REPEATS):
            single.append(_map_seconds(folder, client))
    finally:
        cluster.TASKS_PER_WORKER = saved
    rate = statistics.median(_tasks_per_second(client) for _ in range(REPEATS))
    load = (load + os.getloadavg()[0]) / 2
    lm, rm, sm = (statistics.median(v) for v in (local, remote, single))
    need = tasks / rm
    grid = f"{SETTINGS.n_cells}x{SETTINGS.n_cells}x{SETTINGS.n_ics}"
    return [
        dict(name=f"map {grid} sign: 2-worker dask cluster (local pool of 2 = baseline)",
             unit="s", **_timing(remote), baseline=lm, ratio=lm / rm,
             note=(f"cluster {rm:.1f} s, local 2 processes {lm:.1f} s (median of "
                   f"{REPEATS}, alternating; load {load:.1f}); {size} cells per task "
                   f"({tasks} tasks); cluster start, worker check and warm-up {ready:.1f} s")),
        dict(name=f"map {grid} sign on the cluster: 1 cell per task (chosen = baseline)",
             unit="s", **_timing(single), baseline=rm, ratio=rm / sm,
             note=f"1 cell per task {sm:.1f} s, {size} cells per task {rm:.1f} s"),
        dict(name="scheduler: one empty task, submitted and collected (map's pace = baseline)",
             unit="ms", value=1e3 / rate, runs=REPEATS, spread=None, baseline=1e3 / need,
             ratio=rate / need,
             note=(f"{rate:.0f} tasks/s sustained ({EMPTY_TASKS} tasks, median of {REPEATS}); "
                   f"the map needs {need:.2f} tasks/s at {size} cells per task: headroom "
                   f"x{rate / need:.0f}")),
    ]


if __name__ == "__main__":
    for row in run():
        print(f"{row['name']:<60} {row['note']}")
