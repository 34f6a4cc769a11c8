"""Compile saf_core's numba kernels into their on-disk cache (run by `make install`).

The first simulation in a fresh environment otherwise pays numba's compilation
(about 9 s on a 2-core machine) inside the first notebook.  This script exercises
every compiled entry point once, for both forcings (one small simulation, basin study
and map cell each: ``saf_core.studies.cluster.warm_kernels``, which every dask worker
also runs once), and prints how long it took.
"""
from __future__ import annotations

from saf_core.studies.cluster import warm_kernels


def warm() -> float:
    """Seconds to compile (or load) every kernel a map cell uses (as a dask worker does)."""
    return warm_kernels()["seconds"]


if __name__ == "__main__":
    print(f"saf_core compiled kernels cached in {warm():.1f} s")
