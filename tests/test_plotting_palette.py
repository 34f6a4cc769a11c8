"""One colour per mode across the book: ``saf_core.plotting`` owns the palette.

Every figure helper that colours something by mode takes the colour from
``mode_color(k)``; a map region where mode k is the stable one gets a tint of the same
hue.  Checked on the artists the helpers draw (not on the helpers' source), and on the
notebooks, which must not define mode colours of their own.
"""
import colorsys
import json
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.colors import to_hex, to_rgb  # noqa: E402

from saf_core.plotting import (MODE_COLORS, mode_category_colors, mode_color,  # noqa: E402
                               mode_tint, plot_basin_fractions, plot_category_map,
                               plot_modal_envelopes, stability_code_colors)

BOOK = Path(__file__).resolve().parent.parent / "book"


def hue(color) -> float:
    return colorsys.rgb_to_hsv(*to_rgb(color))[0]


def test_modes_have_distinct_colours():
    assert len(set(MODE_COLORS)) == len(MODE_COLORS)
    assert [mode_color(k) for k in (1, 2, 3, 4)] == list(MODE_COLORS[:4])
    with pytest.raises(ValueError, match="k"):
        mode_color(0)


def test_basin_bars_take_the_mode_colours():
    fig, ax = plt.subplots()
    plot_basin_fractions(ax, {2: 0.5, 4: 0.5}, n_modes=4)
    bars = [to_hex(p.get_facecolor()) for p in ax.patches]
    plt.close(fig)
    assert bars[:4] == [mode_color(k) for k in (1, 2, 3, 4)]


def test_envelopes_take_the_mode_colours():
    fig, ax = plt.subplots()
    t = np.linspace(0, 1, 5)
    plot_modal_envelopes(ax, t, np.ones((3, 5)), A_star=[1, 1, 1])
    lines = [to_hex(line.get_color()) for line in ax.lines]
    plt.close(fig)
    assert lines[0::2] == [mode_color(k) for k in (1, 2, 3)]   # envelope, then its A*


@pytest.mark.parametrize("k", [1, 2, 3, 4])
def test_map_tints_keep_the_hue_of_their_mode(k):
    turn = abs(hue(mode_tint(k)) - hue(mode_color(k)))
    assert min(turn, 1 - turn) < 0.01   # hue is an angle (red sits at 0 = 1)
    assert sum(to_rgb(mode_tint(k))) > sum(to_rgb(mode_color(k)))   # lighter


def test_category_maps_colour_a_mode_region_with_that_mode():
    codes = stability_code_colors(["SUU", "USU", "UUS", "SSU"])
    assert [codes[c] for c in ("SUU", "USU", "UUS")] == [mode_tint(k) for k in (1, 2, 3)]
    cats = mode_category_colors((2, 4))
    assert cats["mode 2"] == mode_tint(2) and cats["mode 4"] == mode_tint(4)
    # and plot_category_map draws them as given
    fig, ax = plt.subplots()
    plot_category_map(ax, [0, 1], [0, 1], [["mode 2", "mode 4"], ["mode 4", "mode 2"]],
                      order=list(cats), colors=cats, annotate=False, legend=False)
    cmap = ax.images[0].get_cmap()
    plt.close(fig)
    drawn = [to_hex(cmap(i)) for i in range(2)]
    assert drawn == [cats["mode 2"], cats["mode 4"]]


def test_notebooks_take_mode_colours_from_the_palette():
    # A notebook may colour saddle types or runs as it likes, but a colour map keyed by
    # mode ("mode 2") or by stability code ("SUU") must come from saf_core.plotting.
    found = []
    for path in sorted(BOOK.glob("*.ipynb")):
        for cell in json.loads(path.read_text())["cells"]:
            text = "".join(cell["source"])
            for m in re.finditer(r'"(mode \d|[SU]{2,4})"\s*:\s*"(#[0-9a-fA-F]{6}|C\d|0\.\d+)"', text):
                found.append(f"{path.name}: {m.group(0)}")
    assert found == []
