"""Evidence for the simulated maps' slow-transient threshold (``SLOW_EFOLDS``).

A map cell where some runs settle on a limit cycle that the slow flow calls unstable
is a "slow transient" when that instability is too weak to show within the time
limit.  How many e-foldings of the predicted growth rate does a run need to leave such
a cycle?  For every stored cell with a reached-but-unstable mode ``k``, the runs the
map labelled ``k`` (at most ``--runs`` of them) are simulated without early stop to
``--t-end`` slowest decay times, labelled every half decay time (frequency from the
switches of the last decay time, as in :mod:`saf_core.simulation.basins`), and the time they
last carry label ``k`` is recorded.  ``lambda t_leave`` is then the number of
e-foldings the instability took to show; runs still on ``k`` at ``--t-end`` are
censored.  The summary compares the runs still on the cycle at the maps' time limit
that left it later with the cells where none of them ever left: ``SLOW_EFOLDS`` must
exceed the e-foldings within the time limit of every cell with a late departure, and
not exceed those of the next cell where no run ever left (``tests/test_simulated_maps.py`` checks it against the JSON).

    python tools/slow_efolds_evidence.py book/data/maps_sign.parquet book/data/maps_heaviside.parquet \
        --out book/data/maps_slow_efolds.json
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from saf_core import LockedCycleLabeller, axial_eigenvalues, modal_amplitudes, read_map, simulate
from saf_core.simulation.basins import slowest_decay_time
from saf_core.studies.simulated_maps import cell_chain
from saf_core.studies.sweeps import study_basins


def _leave_time(ch, forcing, labeller, x0, v0, k, tau, t_end):
    """Last sampled time (in decay times) the run carries label ``k``; None if never,
    ``inf`` if it still does at ``t_end``."""
    t_eval = np.arange(1.0, t_end + 1e-9, 0.5) * tau
    res = simulate(ch, forcing, x0, v0, (0.0, t_end * tau), t_eval=t_eval)
    ts = np.sort(res.t_switch)
    lo = np.searchsorted(ts, res.t - tau, side="right")
    hi = np.searchsorted(ts, res.t, side="right")
    freq = np.full(res.t.size, np.nan)
    for i, (a, b) in enumerate(zip(lo, hi)):
        if b - a >= 3:
            freq[i] = np.pi * (b - a - 1) / (ts[b - 1] - ts[a])
    labels = labeller.label_states(res.x.T, res.v.T, freq)
    on = np.flatnonzero(labels == k)
    if on.size == 0:
        return None
    if res.t.size < t_eval.size:          # stopped early (diverged): it left
        return float(res.t[on[-1]] / tau)
    if on[-1] == labels.size - 1:
        return float("inf")
    return float(res.t[on[-1]] / tau)


def summarise(records, t_max: float = 40.0) -> dict:
    """What bounds the threshold: runs still on the cycle at the time limit ``t_max``
    that left it later (the e-foldings they took, and the e-foldings their cells' time
    limit holds) against cells where no run on the cycle at ``t_max`` ever left."""
    late = [r for r in records if r["left"] and r["t_leave"] > t_max]
    on_at_limit = {}
    for r in records:
        if not r["left"] or r["t_leave"] > t_max:
            key = (r["plane"], *[v for k, v in r.items() if k.startswith("q")], r["mode"])
            on_at_limit.setdefault(key, []).append(r)
    never = [v[0]["efolds_in_time_limit"] for v in on_at_limit.values()
             if not any(r["left"] for r in v)]
    rounded = lambda v: round(float(v), 2)                             # noqa: E731
    return {
        "runs": len(records), "left_before_time_limit": sum(
            r["left"] and r["t_leave"] <= t_max for r in records),
        "late_departures": len(late),
        "late_departures_efolds_to_leave": sorted(rounded(r["efolds_to_leave"]) for r in late),
        "late_departures_cells_efolds_in_time_limit": sorted(
            {rounded(r["efolds_in_time_limit"]) for r in late}),
        "cells_on_cycle_at_time_limit": len(on_at_limit),
        "cells_where_no_run_left": len(never),
        "cells_where_no_run_left_efolds_in_time_limit": sorted(rounded(v) for v in never),
        # SLOW_EFOLDS must exceed the first and not exceed the second
        "slow_efolds_lower_bound": max((rounded(r["efolds_in_time_limit"]) for r in late),
                                       default=None),
        "slow_efolds_upper_bound": min((rounded(v) for v in never if not late or v > max(
            r["efolds_in_time_limit"] for r in late)), default=None),
        "time_limit_decay_times": t_max}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("stores", nargs="+", type=Path)
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--t-end", type=float, default=120.0)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    start, cpu = time.perf_counter(), time.process_time()
    records = []
    for store in args.stores:
        frame, settings = read_map(store)
        forcing = settings.forcing()
        names = settings.names
        for _, row in frame[(frame["error"] == "") & (frame["extra"] != "")].iterrows():
            ch = cell_chain(row, settings)
            tau = slowest_decay_time(ch)
            bf = study_basins(ch, forcing, settings.options, n_ics=settings.n_ics,
                              seed=settings.seed)
            labeller = LockedCycleLabeller(ch, forcing)
            growth = axial_eigenvalues(ch, forcing)
            for k in (int(v) for v in row["extra"].split(",")):
                rate = float(np.nanmax(growth[k - 1]))
                for i in np.flatnonzero(bf.labels == k)[:args.runs]:
                    t_leave = _leave_time(ch, forcing, labeller, bf.initial.x[i],
                                          bf.initial.v[i], k, tau, args.t_end)
                    if t_leave is None:
                        continue
                    records.append({
                        "plane": settings.plane, names[0]: float(row[names[0]]),
                        names[1]: float(row[names[1]]), "mode": k, "ic": int(i),
                        "rate_per_decay_time": rate * tau,
                        "efolds_in_time_limit": rate * tau * bf.t_max,
                        "t_leave": t_leave, "efolds_to_leave": rate * tau * t_leave,
                        "left": bool(np.isfinite(t_leave))})
                    print(records[-1], flush=True)
    summary = {**summarise(records, t_max=settings.study().basin_settings().t_max),
               "t_end_decay_times": args.t_end,
               "runs_per_mode": args.runs, "seconds": round(time.perf_counter() - start, 1),
               "cpu_seconds": round(time.process_time() - cpu, 1),
               "stores": [str(s) for s in args.stores]}
    print(json.dumps(summary, indent=1))
    if args.out is not None:
        args.out.write_text(json.dumps({"summary": summary, "runs": records}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
