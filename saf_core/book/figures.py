"""Figures of the book's pages: PNGs that carry the size of their smallest text.

The book's browser test reads that size from every figure a page shows and scales it by
the shown / natural width, so it can fail a figure whose text a reader cannot read.
:func:`use_book_figures` makes the notebooks' inline figures such PNGs; the static
sliders' frames (:mod:`saf_core.book.widgets`) are drawn by :func:`figure_png` too.
"""
from __future__ import annotations

import base64
import io
import struct
import zlib

#: Resolution of the figures of the book's pages (matplotlib's default).
FIGURE_DPI = 100
#: PNG text key under which a book figure carries the size of its smallest text, in
#: pixels of the image; the book's browser test turns it into CSS pixels on screen.
FONT_KEY = "saf-min-font-px"


def smallest_text_px(fig, dpi: float) -> float:
    """Size, in pixels at ``dpi``, of the smallest visible non-empty text of a drawn figure
    (tick labels, axis labels, legends, titles, annotations); ``inf`` if it has none.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from saf_core.book.figures import smallest_text_px
    >>> fig, ax = plt.subplots()
    >>> _ = ax.set_xlabel("x", fontsize=14); ax.tick_params(labelsize=9)
    >>> fig.canvas.draw()
    >>> smallest_text_px(fig, dpi=72)
    9.0
    >>> plt.close(fig)
    """
    from matplotlib.text import Text

    sizes = [t.get_fontsize() for t in fig.findobj(Text)
             if t.get_visible() and t.get_text().strip() and t.get_alpha() != 0]
    return min(sizes) * dpi / 72 if sizes else float("inf")


def _png_with_text(png: bytes, key: str, value: str) -> bytes:
    """``png`` with a tEXt chunk ``key=value`` inserted before its final IEND chunk."""
    data = key.encode("latin-1") + b"\0" + value.encode("latin-1")
    chunk = struct.pack(">I", len(data)) + b"tEXt" + data
    chunk += struct.pack(">I", zlib.crc32(b"tEXt" + data) & 0xFFFFFFFF)
    if png[-12:-8] != b"\0\0\0\0" or png[-8:-4] != b"IEND":
        raise ValueError("`png` does not end with an IEND chunk")
    return png[:-12] + chunk + png[-12:]


def figure_png(fig, dpi: int = FIGURE_DPI, close: bool = True) -> bytes:
    """PNG bytes of a matplotlib figure (closed afterwards unless ``close=False``).

    The PNG carries, under the text key :data:`FONT_KEY`, the pixel size of the
    figure's smallest text, so a browser test can tell how large it appears on screen.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from saf_core.book.figures import figure_png
    >>> fig, ax = plt.subplots()
    >>> figure_png(fig)[:4]
    b'\\x89PNG'
    """
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    png = _png_with_text(buf.getvalue(), FONT_KEY, f"{smallest_text_px(fig, dpi):.2f}")
    if close:
        plt.close(fig)
    return png


def use_book_figures(shell=None) -> None:
    """Show the figures of a notebook as :func:`figure_png` draws them (at
    :data:`FIGURE_DPI`, carrying their smallest text size).

    Call it in a notebook's set-up cell after ``import matplotlib.pyplot``: it replaces
    the PNG formatter that matplotlib's inline backend registers.  Outside IPython it
    does nothing.
    """
    if shell is None:
        try:
            from IPython import get_ipython
        except ImportError:
            return
        shell = get_ipython()
    if shell is None:
        return
    import matplotlib
    import matplotlib.pyplot as plt
    from matplotlib.figure import Figure

    # Load the backend now: matplotlib's inline backend registers its own PNG formatter
    # when its module is first imported (at the first figure otherwise), which would
    # replace this one.
    plt.switch_backend(matplotlib.get_backend())

    formatter = shell.display_formatter.formatters["image/png"]
    formatter.for_type(Figure, lambda fig: base64.b64encode(
        figure_png(fig, FIGURE_DPI, close=False)).decode("ascii"))
