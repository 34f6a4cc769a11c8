"""Recompute the paper's stability maps by simulation (``make maps``): ``saf maps`` with
the repository's folders.

``--fidelity full`` writes the stores the book reads, ``book/data/maps_sign.parquet``
and ``book/data/maps_heaviside.parquet``, each with its settings in a ``.json`` next to
it (commit both).  ``--fidelity ci`` computes the coarse grid of the ci build
(``saf_core.studies.simulated_maps.CI_GRID``, also what chapters 4 and 5 compute at
``FIDELITY=ci``) into ``_build/maps-ci/``.  Every other option is ``saf maps``'s
(``saf maps --help``), e.g. ``--scheduler tcp://HOST:PORT`` (or ``SAF_SCHEDULER``) to
run the cells on a dask cluster.
After each map the exact codes of its cells' own chains (``saf_core.exact_stability_map``
at the map's beta, eps, x0) go to ``maps_<plane>_exact.csv`` next to its store
(``saf_core.studies.map_reasons``, issue #18); ``--exact-only`` computes just those.
Runs are resumable: interrupt and rerun the same command to finish the missing cells.
Designs are cached on disk (``SAF_CACHE_DIR``), so a rerun after a code change that
leaves the design module alone only re-simulates.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from saf_core.cli import main as saf_main

REPO = Path(__file__).resolve().parents[1]
OUT_DIRS = {"full": REPO / "book" / "data", "ci": REPO / "_build" / "maps-ci"}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--fidelity", choices=sorted(OUT_DIRS), default="full")
    parser.add_argument("--out-dir", type=Path, default=None)
    known, rest = parser.parse_known_args(argv)
    out = known.out_dir or OUT_DIRS[known.fidelity]
    out.mkdir(parents=True, exist_ok=True)
    return saf_main(["maps", "--fidelity", known.fidelity, "--out-dir", str(out), *rest])


if __name__ == "__main__":
    raise SystemExit(main())
