"""Check chapter 7's early-stop rule against runs taken to the time limit.

Usage::

    python tools/early_stop_check.py [--n-ics N]

Designs chapter 7's 18 random chains (4, 5 and 6 masses, the chapter's seed and
designer settings) and simulates each from ``N`` starts three ways: every run to the
time limit (``settle=False``); the plain early stop (``settle=True``: a run stops once
it has stayed on any mode's cycle for three checks); and the chapter's rule (early stop
only on modes whose exact cycle is stable, ``BasinSettings.settle_modes``).  Prints, per
chain, the share of starts whose label differs from the full-length one under each
early stop, and the CPU seconds of each way; the totals close the report.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import saf_core as saf
from saf_core.studies.map_reasons import stable_modes

BETA, EPS, N_CHAINS, SEED = 0.02, 0.02, 6, 2026  # as in book/07_beyond.ipynb


def random_chains(n, count, rng):
    """Chapter 7's chains: designed for sorted random q in [0.3, 2.5], screen off."""
    while count:
        try:
            yield saf.design_for_q(np.sort(rng.uniform(0.3, 2.5, n - 1)), beta=BETA,
                                   screen="off")
            count -= 1
        except saf.DesignError:
            continue


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-ics", type=int, default=100)
    args = parser.parse_args(argv)
    sign = saf.SignForcing(eps=EPS)
    rng = np.random.default_rng(SEED)
    cpu = {"full length": 0.0, "plain early stop": 0.0, "exact-stable early stop": 0.0}
    differ = {"plain early stop": 0, "exact-stable early stop": 0}
    total = 0
    for n in (4, 5, 6):
        for found, chain in enumerate(random_chains(n, N_CHAINS, rng), start=1):
            exact = saf.exact_stability_code(chain, sign)
            stable = stable_modes(exact)
            ways = {"full length": {"settle": False}, "plain early stop": {},
                    "exact-stable early stop": {"settle_modes": stable}}
            labels = {}
            for way, options in ways.items():
                start = time.process_time()
                settings = saf.BasinSettings(n_ics=args.n_ics, seed=found, **options)
                labels[way] = saf.basin_fractions(chain, sign, settings, progress=False,
                                                  n_workers=1).labels
                cpu[way] += time.process_time() - start
            total += args.n_ics
            shares = {way: float(np.mean(labels[way] != labels["full length"]))
                      for way in differ}
            for way in differ:
                differ[way] += int(np.sum(labels[way] != labels["full length"]))
            print(f"n={n} chain {found}: exact code {exact}; labels differing from full "
                  f"length: plain {shares['plain early stop']:.0%}, exact-stable "
                  f"{shares['exact-stable early stop']:.0%}", flush=True)
    print(f"starts: {total}; differing labels: " + ", ".join(f"{w} {k}" for w, k in differ.items()))
    print("CPU seconds: " + ", ".join(f"{w} {s:.1f}" for w, s in cpu.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
