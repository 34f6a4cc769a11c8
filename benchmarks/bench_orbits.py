"""Exact periodic orbits (saf_core.orbits): what an orbit, a branch and an exact map cost.

Rows (``python -m benchmarks bench_orbits``), each against a baseline timed in this run:

* **one 3-DOF orbit with its multipliers** (the mode-1 relay cycle of the chain of
  ``design_for_q([1.067, 0.422], beta=0.02)``, after a warm-up call): median of
  ``REPEATS`` calls; baseline: the same multipliers from central differences of the
  exact simulator's return map (10 runs of one period, median of 5).  Goal: <= 5 ms.
* **a 200-point branch** in beta (``continue_orbit``, fixed step, the 2-DOF chain
  designed for q = 2.0247, across its torus threshold, located to 1e-8); baseline: the
  same 200 orbits found from scratch.  Goal: <= 2 s.
* **the exact codes of all 900 cells of the committed sign map**
  (``book/data/maps_sign.parquet``, the cells' stored chains, ``exact_stability_map``
  on 2 worker processes); baseline: every 10th cell on 1 process, scaled to 900.
  Goal: <= 30 s on 2 cores.

Wall times follow the load of the shared machine; the load average is reported.
"""
from __future__ import annotations

import os
import time
import warnings
from pathlib import Path

import numpy as np

import saf_core as saf

REPEATS = 30
THREE = saf.Chain([1.0, 2.1209271638258964, 0.11968222857311243],
                  [1.0, 1.361685745523224, 0.29716585256607686], beta=0.02)
AT_THRESHOLD = saf.Chain([1.0, 0.05685232], [1.0, 0.28612391], beta=0.03)
MAP = Path(__file__).resolve().parent.parent / "book" / "data" / "maps_sign.parquet"


def _median(fn, repeats):
    """Median wall time with its 10-90 % spread, and the median CPU time of this process
    (on a loaded shared machine the CPU time is the steadier measure)."""
    times, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return (float(np.median(times)), float(np.percentile(times, 10)),
            float(np.percentile(times, 90)), float(np.median(cpu)))


def _row(name, value, baseline, goal, note):
    return dict(name=name, value=value, baseline=baseline, ratio=baseline / value,
                note=f"{note}; goal {goal}; load {os.getloadavg()[0]:.1f}")


def _fd_multipliers(orbit):
    """The multipliers the other way: central differences of the simulator's return map
    to the switching surface (2 (2n - 1) runs of one period), as tests/test_orbits.py does."""
    ch, f = orbit.chain, orbit.forcing
    z0 = np.concatenate([orbit.x0, orbit.v0])
    keep = np.delete(np.arange(z0.size), 2 * ch.n - 1)
    h = 1e-6 * np.max(np.abs(z0))

    def ret(z):
        res = saf.simulate(ch, f, z[:ch.n], z[ch.n:], (0.0, 1.5 * orbit.period))
        x, v = res.state_at([res.t_switch[orbit.n_switches - 1]])
        return np.concatenate([x[:, 0], v[:, 0]])[keep]

    J = np.empty((keep.size, keep.size))
    for col, i in enumerate(keep):
        e = np.zeros_like(z0)
        e[i] = h
        J[:, col] = (ret(z0 + e) - ret(z0 - e)) / (2 * h)
    return np.linalg.eigvals(J)


def _orbit_row():
    forcing = saf.SignForcing(0.02)
    orbit = saf.periodic_orbit(THREE, forcing, 1)
    med, lo, hi, cpu = _median(lambda: saf.periodic_orbit(THREE, forcing, 1), REPEATS)
    base, _, _, base_cpu = _median(lambda: _fd_multipliers(orbit), 5)
    return _row("orbits: one 3-DOF orbit + multipliers", med, base, "<= 5 ms",
                f"median {med * 1e3:.2f} ms wall (10-90 %: {lo * 1e3:.2f}-{hi * 1e3:.2f}), "
                f"{cpu * 1e3:.2f} ms CPU, of {REPEATS}; finite-difference multipliers by "
                f"simulation {base * 1e3:.2f} ms wall / {base_cpu * 1e3:.2f} ms CPU")


def _branch_row():
    forcing = saf.SignForcing(0.02)
    span = 0.02
    t, c = time.perf_counter(), time.process_time()
    branch = saf.continue_orbit(AT_THRESHOLD, forcing, 1, parameter="beta", to=0.03 - span,
                                n_points=200, max_step=span / 200)
    wall, cpu = time.perf_counter() - t, time.process_time() - c
    t, c = time.perf_counter(), time.process_time()
    for beta in branch.values:
        saf.periodic_orbit(saf.Chain(AT_THRESHOLD.masses, AT_THRESHOLD.stiffnesses, beta=beta),
                           forcing, 1)
    base, base_cpu = time.perf_counter() - t, time.process_time() - c
    found = ", ".join(f"{c.kind} at beta = {c.value:.8f}" for c in branch.changes)
    return _row("orbits: 200-point branch (beta)", wall, base, "<= 2 s",
                f"{branch.values.size} points in {wall:.2f} s wall / {cpu:.2f} s CPU ({found}); "
                f"the same orbits from scratch {base:.2f} s / {base_cpu:.2f} s CPU")


def _map_row():
    from saf_core.studies.simulated_maps import cell_chain, read_map

    frame, settings = read_map(MAP)
    x, y = settings.axes
    chains = np.empty((y.size, x.size), dtype=object)
    for _, row in frame.iterrows():
        r = int(np.argmin(np.abs(y - row["q2"])))
        c = int(np.argmin(np.abs(x - row["q1"])))
        chains[r, c] = None if row["error"] else cell_chain(row, settings)
    sub = np.empty_like(chains)
    sub.ravel()[::10] = chains.ravel()[::10]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t = time.perf_counter()
        one = saf.exact_stability_map(x, y, chains=sub, eps=settings.eps, n_workers=1)
        base = (time.perf_counter() - t) * 10
        t = time.perf_counter()
        full = saf.exact_stability_map(x, y, chains=chains, eps=settings.eps, n_workers=2)
        wall = time.perf_counter() - t
    agree = int(np.sum(full.code == full.layers["averaged"]))
    return _row("orbits: exact codes of 900 map cells", wall, base, "<= 30 s on 2 cores",
                f"{wall:.1f} s on 2 workers; 1 worker on 90 cells x 10 = {base:.1f} s; "
                f"exact code = Table 1 in {agree} of {full.code.size} cells "
                f"(sample of 1 worker: {int(np.sum(one.code != ''))} cells)")


def run():
    return [_orbit_row(), _branch_row(), _map_row()]
