"""Draw the README's figure, docs/stability_map.png, with saf_core.

The stability codes of the 3-DOF chain under sign forcing in the (q1, q2) plane
(Table 1, Fig. 4 of the paper), from ``saf.stability_map_q``.  Run
``python tools/make_readme_figure.py`` after a change that moves the map.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import saf_core as saf  # noqa: E402
from saf_core.plotting import plot_category_map  # noqa: E402

OUT = Path(__file__).resolve().parent.parent / "docs" / "stability_map.png"
#: The colours of chapter 4's Fig. 4.
CODE_COLORS = {"SUU": "#9ecae1", "USU": "#a1d99b", "UUS": "#fdae6b", "SSU": "#3182bd",
               "SUS": "#e6550d", "USS": "#31a354", "SSS": "#756bb1"}


def main() -> None:
    q = np.linspace(0.05, 3.5, 240)
    smap = saf.stability_map_q(q, q)
    fig, ax = plt.subplots(figsize=(4.6, 3.9))
    plot_category_map(ax, smap.x, smap.y, smap.code, order=list(CODE_COLORS),
                      colors=CODE_COLORS, names=("q_1", "q_2"))
    ax.set_aspect("equal")
    fig.tight_layout()
    OUT.parent.mkdir(exist_ok=True)
    fig.savefig(OUT, dpi=90)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
