"""Evidence for the basin settle rule (issue 11, part 3): per-IC labels of the current
rule (checks every 1 slowest decay time, 3 agreeing checks) against a shorter rule
(0.5 decay times, 2 checks), and both against runs with no early stop (40 decay times),
on the chains of chapters 3-7 and chains near the thresholds, both forcings.

    python tools/settle_rule_evidence.py [--n-ics 400]
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import pandas as pd

import saf_core as saf

SIGN = saf.SignForcing(0.02)
HEAV = saf.HeavisideForcing(0.05, 0.03)


def chains():
    q = lambda *v: saf.design_for_q(list(v), beta=0.02)                     # noqa: E731
    qt = lambda *v: saf.design_for_q_tilde(list(v), eps=0.05, beta=0.02)      # noqa: E731
    return {
        "ch3 2-DOF q=0.39": (q(0.39), SIGN), "ch3 2-DOF q=0.75": (q(0.75), SIGN),
        "near q=0.5 (0.52)": (q(0.52), SIGN), "near q=2 (1.95)": (q(1.95), SIGN),
        "ch4 SUU (0.1, 0.1)": (q(0.1, 0.1), SIGN), "ch4 SSU (1.067, 0.422)": (q(1.067, 0.422), SIGN),
        "ch4/6 SSS (1.14, 1.19)": (q(1.14, 1.19), SIGN), "ch4 SSS' (1.14, 1.191)": (q(1.14, 1.191), SIGN),
        "near q1=2 (1.97, 1.0)": (q(1.97, 1.0), SIGN), "near q2/q1=2 (0.8, 1.58)": (q(0.8, 1.58), SIGN),
        "ch7 (1.2, 3.2)": (q(1.2, 3.2), SIGN),
        "ch5 a (1.66, 1.23)": (qt(None, 1.66, None, 1.23), HEAV),
        "ch5 b (1.55, 1.55)": (qt(None, 1.55, None, 1.55), HEAV),
        "ch5 c (1.23, 1.77)": (qt(None, 1.23, None, 1.77), HEAV),
        "near q~=1 (1.05, 1.5)": (qt(None, 1.05, None, 1.5), HEAV),
        "near q~=2 (1.95, 1.3)": (qt(None, 1.95, None, 1.3), HEAV),
        "ch7 Heaviside q~3=1.5": (qt(None, None, 1.5, None), HEAV),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n-ics", type=int, default=400)
    args = parser.parse_args(argv)
    rows = []
    for name, (ch, forcing) in chains().items():
        ics = saf.sample_initial_conditions(ch, forcing, n=args.n_ics, seed=0)
        out = {}
        for rule, opts in {"old": {}, "new": {"window": 0.5, "settle_checks": 2},
                           "long": {"settle": False}}.items():
            t0 = time.perf_counter()
            bf = saf.basin_fractions(ch, forcing, saf.BasinSettings(**opts), ics=ics,
                                     n_workers=1, progress=False)
            out[rule] = (bf.labels, time.perf_counter() - t0)
        old, new, long = (out[r][0] for r in ("old", "new", "long"))
        rows.append({"chain": name, "code": saf.stability_code(ch, forcing),
                     "new = old": int(np.sum(new == old)), "old = long": int(np.sum(old == long)),
                     "new = long": int(np.sum(new == long)), "n": len(old),
                     "speed-up new/old": out["old"][1] / out["new"][1],
                     "old s": out["old"][1], "new s": out["new"][1]})
        print(rows[-1], flush=True)
    table = pd.DataFrame(rows)
    pd.set_option("display.width", 200)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.2f}"))
    tot = table[["new = old", "old = long", "new = long", "n"]].sum()
    print(f"total: new=old {tot['new = old']}/{tot['n']}, old=long {tot['old = long']}/{tot['n']}, "
          f"new=long {tot['new = long']}/{tot['n']}; time old {table['old s'].sum():.1f} s, "
          f"new {table['new s'].sum():.1f} s")


if __name__ == "__main__":
    main()
