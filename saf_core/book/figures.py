"""Figures of the book's pages: PNGs that carry the size of their smallest text.

The book's browser test reads that size from every figure a page shows and scales it by
the shown / natural width, so it can fail a figure whose text a reader cannot read.
:func:`use_book_figures` makes the notebooks' inline figures such PNGs.  The static
sliders' frames (:mod:`saf_core.book.widgets`) are drawn by a :class:`FrameLayout`:
one layout and one image size for all frames of a slider, so the picture does not
jump when the reader moves it, and no layout is computed for every frame.
"""
from __future__ import annotations

import base64
import io
import itertools
import struct
import zlib

import numpy as np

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


#: The subplot parameters (``Figure.subplotpars``) a :class:`FrameLayout` keeps.
SUBPLOT_PARAMS = ("left", "right", "bottom", "top", "wspace", "hspace")


def _draw_agg(fig, dpi):
    """Draw ``fig`` at ``dpi`` on an Agg canvas; returns the canvas (its renderer has
    the text extents of this drawing)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig.set_dpi(dpi)
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    return canvas


def _unclipped(ax):
    """The children of ``ax`` that may reach outside it: visible, in the layout and not
    clipped (legends, texts, annotations; clipped lines, patches and images stay inside)."""
    own = (ax.xaxis, ax.yaxis, ax.patch, *_titles(ax), *ax.spines.values())
    return [a for a in ax.get_children() if a.get_visible() and a.get_in_layout()
            and not (a.get_clip_on() and (a.get_clip_box() is not None or a.get_clip_path() is not None))
            and not any(a is b for b in own)]


def _titles(ax):
    return ax.title, ax._left_title, ax._right_title


def _drawn_extent(ax, renderer):
    """What ``ax.get_tightbbox(renderer)`` gives right after a draw, at a third of its
    cost: the draw has placed the titles and axis labels, so only the tick labels are
    measured again (matplotlib's own measure, ``Axis._get_ticklabel_bboxes``)."""
    from matplotlib.transforms import Bbox

    boxes = [ax.get_window_extent(renderer)]
    for axis in (ax.xaxis, ax.yaxis):
        if ax.axison and axis.get_visible():
            tlb1, tlb2 = axis._get_ticklabel_bboxes(axis._update_ticks(), renderer)
            boxes += [*tlb1, *tlb2]
            boxes += [t.get_window_extent(renderer) for t in (axis.label, axis.offsetText)
                      if t.get_visible() and t.get_text()]
    boxes += [t.get_window_extent(renderer) for t in _titles(ax)
              if t.get_visible() and t.get_text()]
    boxes += [a.get_tightbbox(renderer) for a in _unclipped(ax)]
    return Bbox.union([b for b in boxes if b is not None and np.all(np.isfinite(b.extents))])


def _fits(fig, renderer) -> bool:
    """Every axes' decorations (tick labels, axis labels, titles, legends, unclipped
    texts) and every figure text lie inside the figure, and no two of them overlap
    (``fig`` as just drawn on ``renderer``)."""
    boxes = [_drawn_extent(ax, renderer) for ax in fig.axes if ax.get_visible()]
    boxes += [t.get_window_extent(renderer) for t in fig.texts
              if t.get_visible() and t.get_text().strip()]
    frame = fig.bbox
    inside = all(frame.x0 <= b.x0 and b.x1 <= frame.x1 and frame.y0 <= b.y0 and b.y1 <= frame.y1
                 for b in boxes)
    return inside and not any(a.overlaps(b) for a, b in itertools.combinations(boxes, 2))


class FrameLayout:
    """One layout for all frames of a slider: the first frame's tight layout, kept.

    :meth:`png` lays out the first figure it is given with ``tight_layout`` and keeps its
    subplot parameters (:data:`SUBPLOT_PARAMS`); every later figure gets the same ones,
    and every PNG has the full figure size at ``dpi`` (no ``bbox_inches="tight"``
    crop).  Each frame is checked once drawn: if an axes' decorations or a figure text
    leave the figure or overlap another's, the frame is laid out tight on its own and the
    kept margins widen to hold it as well (counted in :attr:`relaid`).  If the first
    frame fails the check even after its tight layout, every frame gets its own tight
    layout (same image size still).  The PNGs carry their smallest text size as
    :func:`figure_png`'s do.

    Parameters
    ----------
    dpi : int
        Resolution of the frames.

    Attributes
    ----------
    params : dict or None
        The kept subplot parameters (None before the first frame).
    relaid : int
        Frames that needed a tight layout of their own after the first.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from saf_core.book.figures import FrameLayout
    >>> def draw(k):
    ...     fig, ax = plt.subplots(figsize=(2, 1.5))
    ...     ax.plot([0, 1], [0, k])
    ...     return fig
    >>> layout = FrameLayout(dpi=50)
    >>> frames = [layout.png(draw(k)) for k in (1, 2)]
    >>> from PIL import Image
    >>> [Image.open(io.BytesIO(f)).size for f in frames]    # 2 x 1.5 inches at 50 dpi
    [(100, 75), (100, 75)]
    >>> sorted(layout.params) == sorted(SUBPLOT_PARAMS), layout.relaid
    (True, 0)
    """

    def __init__(self, dpi: int = FIGURE_DPI):
        self.dpi = dpi
        self.params = None
        self.relaid = 0
        self._checked = True

    def _tight(self, fig):
        fig.tight_layout()
        return {k: getattr(fig.subplotpars, k) for k in SUBPLOT_PARAMS}

    def _widest(self, other):
        """The kept parameters widened to ``other``'s margins and gaps where larger."""
        p = self.params
        return {"left": max(p["left"], other["left"]), "bottom": max(p["bottom"], other["bottom"]),
                "right": min(p["right"], other["right"]), "top": min(p["top"], other["top"]),
                "wspace": max(p["wspace"], other["wspace"]),
                "hspace": max(p["hspace"], other["hspace"])}

    def png(self, fig, close: bool = True) -> bytes:
        """PNG bytes of ``fig`` laid out as the slider's other frames (closed unless
        ``close=False``)."""
        import matplotlib.image as mimage
        import matplotlib.pyplot as plt

        fig.set_dpi(self.dpi)
        if self.params is None:
            self.params = self._tight(fig)
            canvas = _draw_agg(fig, self.dpi)
            self._checked = _fits(fig, canvas.get_renderer())
        elif not self._checked:
            self._tight(fig)
            canvas = _draw_agg(fig, self.dpi)
        else:
            fig.subplots_adjust(**self.params)
            canvas = _draw_agg(fig, self.dpi)
            if not _fits(fig, canvas.get_renderer()):
                self.params = self._widest(self._tight(fig))
                fig.subplots_adjust(**self.params)
                canvas = _draw_agg(fig, self.dpi)
                self.relaid += 1
        buf = io.BytesIO()
        mimage.imsave(buf, canvas.buffer_rgba(), format="png", origin="upper", dpi=self.dpi)
        png = _png_with_text(buf.getvalue(), FONT_KEY, f"{smallest_text_px(fig, self.dpi):.2f}")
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
