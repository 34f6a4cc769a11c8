"""Memory of long simulations: ``simulate`` with ``t_eval`` is O(len(t_eval)).

Rows (``python -m benchmarks bench_memory``), each measured as the peak resident set
size (``ru_maxrss``) of a fresh Python process:

* baseline: import saf_core and run a short simulation (numba compilation included):
  the fixed footprint every run pays.
* a 1e8 time-unit span of a 1-DOF chain under sign forcing (about 3e7 switches) with
  1000 output times and ``record_switches=False``.  Goal: peak < 200 MB.
* for scale, the same run over a 1e6 span keeping every switch time
  (``record_switches=True``, 8 bytes per switch): memory that grows with the span.
"""
from __future__ import annotations

import json
import subprocess
import sys

SCRIPT = r"""
import json, resource, sys, time
import numpy as np
import saf_core as saf
span, keep = float(sys.argv[1]), sys.argv[2] == "1"
ch = saf.Chain(masses=[1.0], stiffnesses=[1.0], beta=0.05)
forcing = saf.SignForcing(0.01)
start = time.perf_counter()
res = saf.simulate(ch, forcing, [0.0], [0.01], (0.0, span),
                   t_eval=np.linspace(0.0, span, 1000), record_switches=keep)
elapsed = time.perf_counter() - start
peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps({"peak_mb": peak_mb, "seconds": elapsed, "switches": res.n_switches,
                  "status": res.status, "points": int(res.t.size)}))
"""


def _measure(span: float, keep: bool) -> dict:
    out = subprocess.run([sys.executable, "-c", SCRIPT, repr(span), "1" if keep else "0"],
                         capture_output=True, text=True, check=True, timeout=1800)
    return json.loads(out.stdout.strip().splitlines()[-1])


def run():
    base = _measure(10.0, True)
    rows = [{"name": "simulate memory: baseline (import + JIT + 10 span)",
             "value": base["peak_mb"], "unit": "MB",
             "note": f"peak RSS {base['peak_mb']:.0f} MB"}]
    long = _measure(1e8, False)
    rows.append({"name": "simulate memory: 1e8 span, 1000 t_eval, no switch times",
                 "value": long["peak_mb"], "unit": "MB",
                 "note": (f"peak RSS {long['peak_mb']:.0f} MB (baseline {base['peak_mb']:.0f} MB, "
                          f"+{long['peak_mb'] - base['peak_mb']:.0f} MB) for {long['switches']:.3g} "
                          f"switches in {long['seconds']:.1f} s, {long['points']} points, "
                          f"{long['status']}; goal < 200 MB -> "
                          f"{'OK' if long['peak_mb'] < 200 else 'MISSED'}")})
    kept = _measure(1e6, True)
    rows.append({"name": "simulate memory: 1e6 span keeping switch times",
                 "value": kept["peak_mb"], "unit": "MB",
                 "note": (f"peak RSS {kept['peak_mb']:.0f} MB for {kept['switches']:.3g} switch "
                          f"times (+{kept['peak_mb'] - base['peak_mb']:.0f} MB over baseline)")})
    return rows


if __name__ == "__main__":  # pragma: no cover
    for row in run():
        print(f"{row['name']:<58} {row['note']}")
