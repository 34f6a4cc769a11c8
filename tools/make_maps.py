"""Recompute the paper's stability maps by simulation (``make maps``).

``--fidelity full`` writes the stores the book reads, ``book/data/maps_sign.parquet``
and ``book/data/maps_heaviside.parquet``, each with its settings in a ``.json`` next to
it (commit both).  ``--fidelity ci`` computes the coarse grid of the ci build
(``saf_core.studies.simulated_maps.CI_GRID``, also what chapters 4 and 5 compute at
``FIDELITY=ci``) into ``_build/maps-ci/``.
Runs are resumable: interrupt and rerun the same command to finish the missing cells.
Designs are cached on disk (``SAF_CACHE_DIR``), so a rerun after a code change that
leaves the design module alone only re-simulates.

After each map, the exact codes of its cells' chains (``saf_core.exact_stability_map``
at the map's beta, eps, x0) go to ``maps_<plane>_exact.csv`` next to the store
(``saf_core.studies.map_reasons``, issue #18); ``--exact-only`` recomputes just those for
existing stores.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from saf_core import MapSettings, simulated_map
from saf_core.studies.map_reasons import (exact_map, explain_map, explanation_summary,
                                          write_exact)
from saf_core.studies.simulated_maps import CI_GRID, agreement_summary, read_map

REPO = Path(__file__).resolve().parents[1]
GRIDS = {
    "full": {"sign": {"n_cells": 30, "n_ics": 200}, "heaviside": {"n_cells": 30, "n_ics": 200}},
    "ci": CI_GRID,
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fidelity", choices=sorted(GRIDS), default="full")
    parser.add_argument("--planes", nargs="+", choices=("sign", "heaviside"),
                        default=["sign", "heaviside"])
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes (default: all cores)")
    parser.add_argument("--out-dir", type=Path, default=None)
    parser.add_argument("--exact-only", action="store_true",
                        help="only the exact codes of the existing stores' cells")
    args = parser.parse_args(argv)
    out = args.out_dir or (REPO / "book" / "data" if args.fidelity == "full"
                           else REPO / "_build" / "maps-ci")
    out.mkdir(parents=True, exist_ok=True)
    for plane in args.planes:
        settings = MapSettings.for_plane(plane, **GRIDS[args.fidelity][plane])
        store = out / f"maps_{plane}.parquet"
        start = time.perf_counter()
        if args.exact_only:
            frame, settings = read_map(store)
        else:
            frame = simulated_map(settings, store=store, n_workers=args.workers)
            print(f"{plane}: {len(frame)} cells in {time.perf_counter() - start:.1f} s;",
                  agreement_summary(frame), flush=True)
        start = time.perf_counter()
        exact = exact_map(frame, settings, n_workers=args.workers or 1)
        path = write_exact(exact, store)
        print(f"{plane}: exact codes of {len(exact)} cells in {time.perf_counter() - start:.1f} s "
              f"-> {path.name};", explanation_summary(explain_map(frame, settings, exact)),
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
