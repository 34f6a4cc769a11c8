"""Compile saf_core's numba kernels into their on-disk cache (run by `make install`).

The first simulation in a fresh environment otherwise pays numba's compilation
(about 9 s on a 2-core machine) inside the first notebook.  This script exercises
every compiled entry point once, for both forcings, and prints how long it took.
"""
from __future__ import annotations

import time

import numpy as np


def warm() -> float:
    start = time.perf_counter()
    import saf_core as saf

    ch = saf.Chain(masses=[1.0, 0.5, 0.05], stiffnesses=[1.0, 0.8, 0.79], beta=0.02)
    for forcing in (saf.SignForcing(0.02), saf.HeavisideForcing(0.05, 0.03)):
        start_state = ([0.01, 0.0, 0.0], [0.0, 0.0, 0.05], (0.0, 20.0))
        # streamed output (t_eval) and dense output (state_at) are separate compiled paths
        saf.simulate(ch, forcing, *start_state, t_eval=np.linspace(0.0, 20.0, 5))
        saf.simulate(ch, forcing, *start_state).state_at([10.0])
        saf.basin_fractions(ch, forcing, n_ics=2, t_max=1.0, progress=False, n_workers=1)
        flow = saf.SlowFlow(ch, forcing)
        flow.rhs(np.array([0.3, 0.2, 0.1]))
    from saf_core.design.kernel import modal_log_derivatives

    modal_log_derivatives(np.zeros(6))   # the design search's modal data
    return time.perf_counter() - start


if __name__ == "__main__":
    print(f"saf_core compiled kernels cached in {warm():.1f} s")
