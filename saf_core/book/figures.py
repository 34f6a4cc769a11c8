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

    With ``phone=True`` every frame is first laid out again for a phone
    (:func:`phone_layout`: panels stacked, :data:`PHONE_WIDTH_IN` wide, text the same
    size in points), the first with its tight layout and the later ones with the first's
    subplot parameters, checked as above; a frame with colour bars gets its own full
    phone layout.  The static sliders show these frames below :data:`PHONE_MAX_VIEWPORT`
    px (:mod:`saf_core.book.widgets`).

    Parameters
    ----------
    dpi : int
        Resolution of the frames.
    phone : bool
        Lay every frame out for a phone first.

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

    def __init__(self, dpi: int = FIGURE_DPI, phone: bool = False):
        self.dpi = dpi
        self.phone = phone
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
        bars = self.phone and any(getattr(a, "_colorbar", None) is not None for a in fig.axes)
        if bars:   # colour bars are placed anew by a full phone layout, every frame
            phone_layout(fig)
            self.params = self.params or {}
            canvas = _draw_agg(fig, self.dpi)
        elif self.params is None:
            if self.phone:
                fits = phone_layout(fig)
                self.params = {k: getattr(fig.subplotpars, k) for k in SUBPLOT_PARAMS}
            else:
                self.params = self._tight(fig)
            canvas = _draw_agg(fig, self.dpi)
            self._checked = _fits(fig, canvas.get_renderer()) and (not self.phone or fits)
        elif not self._checked:
            if self.phone:
                phone_layout(fig)
            else:
                self._tight(fig)
            canvas = _draw_agg(fig, self.dpi)
        else:
            if self.phone:
                phone_layout(fig, tight=False)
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


#: Width, in inches, of the phone version of a page figure (see :func:`phone_layout`):
#: at :data:`FIGURE_DPI` it is at most 460 px, shown in the 358 px column of a 390 px
#: phone at 0.78 of its size, so 9 pt text appears at 9.7 CSS px.
PHONE_WIDTH_IN = 4.6
#: Viewport width (CSS px) up to which a page shows the phone version of its figures.
PHONE_MAX_VIEWPORT = 600
#: Height range, in inches, of one panel of a figure stacked for a phone.
PHONE_PANEL_HEIGHT_IN = (2.3, 3.6)


def _grid_cells(fig):
    """``[(axes, row, col)]`` of a figure whose visible axes (colour bars aside) each fill
    one cell of one GridSpec, in reading order; ``None`` when the figure is laid out
    otherwise (spans, insets, axes placed by hand)."""
    cells, grid = [], None
    for ax in fig.axes:
        if not ax.get_visible() or getattr(ax, "_colorbar", None) is not None:
            continue
        spec = ax.get_subplotspec()
        if spec is None or (grid is not None and spec.get_gridspec() is not grid):
            return None
        grid = spec.get_gridspec()
        rows, cols = spec.rowspan, spec.colspan
        if len(rows) != 1 or len(cols) != 1:
            return None
        if not ax.axison and not ax.has_data() and not ax.get_legend():
            continue  # an empty panel (a blank corner of a grid): left out when stacked
        cells.append((ax, rows.start, cols.start))
    return sorted(cells, key=lambda c: (c[1], c[2])) if cells else None


def _take_colorbars(fig):
    """Remove the figure's colour bars; ``[(mappable, parents, label, shrink)]`` to add
    them again once the parents have moved (``None`` for a colour bar not made by
    ``fig.colorbar(..., ax=...)``)."""
    bars = []
    for cax in [a for a in fig.axes if getattr(a, "_colorbar", None) is not None]:
        info = getattr(cax, "_colorbar_info", None)
        if not info or not info.get("parents"):
            return None
        cb = cax._colorbar
        label = cb.long_axis.get_label_text()
        bars.append((cb.mappable, list(info["parents"]), label, info.get("shrink", 1.0)))
        cb.remove()
    return bars


def phone_layout(fig, tight: bool = True) -> bool:
    """Lay ``fig`` out again for a phone, :data:`PHONE_WIDTH_IN` wide; ``False`` if that
    gives overlapping or clipped text (the figure is then unusable and should be shown
    only in its first layout).

    A figure whose panels sit in a grid of several columns gets them stacked in one
    column, each panel keeping its shape (within :data:`PHONE_PANEL_HEIGHT_IN`), with the
    tick labels that shared axes had hidden shown again (one or two rows of more than
    three panels become two columns instead, each former column a row); any other figure is made
    narrower at the same text size.  Either way its text is the same size in points and
    so larger against the figure's width.

    With ``tight=False`` the panels are only moved and the figure resized (no tight
    layout, no check, ``True`` returned): a :class:`FrameLayout` for phones then gives
    every later frame the subplot parameters of its first.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from saf_core.book.figures import phone_layout
    >>> fig, axes = plt.subplots(1, 3, figsize=(7.5, 2.5), sharey=True)
    >>> phone_layout(fig), [round(float(v), 2) for v in fig.get_size_inches()]
    (True, [4.6, 10.8])
    >>> [ax.get_subplotspec().get_geometry()[:2] for ax in axes]
    [(3, 1), (3, 1), (3, 1)]
    >>> plt.close(fig)
    """
    from matplotlib.gridspec import GridSpec

    width, height = fig.get_size_inches()
    engine = fig.get_layout_engine()
    constrained = engine is not None and type(engine).__name__ == "ConstrainedLayoutEngine"
    bars = _take_colorbars(fig)   # the parents of removed colour bars fill their cells again
    cells = _grid_cells(fig) if bars is not None else None
    columns = cells[0][0].get_subplotspec().get_gridspec().ncols if cells else 1
    if cells is None or columns == 1:
        for mappable, parents, label, shrink in bars or []:   # as they were
            fig.colorbar(mappable, ax=parents if len(parents) > 1 else parents[0],
                         label=label, shrink=shrink)
    else:
        nrows, ncols = cells[0][0].get_subplotspec().get_gridspec().get_geometry()
        # a long row of panels (or two rows of them) becomes a column of short rows,
        # each former column a row; other grids one panel per row, in reading order
        transpose = ncols > 3 and nrows <= 2
        rows, cols = (ncols, nrows) if transpose else (len(cells), 1)
        lo, hi = PHONE_PANEL_HEIGHT_IN
        panel = float(np.clip(PHONE_WIDTH_IN / cols * (height / nrows) / (width / ncols),
                              lo / cols, hi))
        extra = 0.5 if fig._suptitle is not None else 0.0
        stacked = GridSpec(rows, cols, figure=fig)
        for k, (ax, r, c) in enumerate(cells):
            ax.set_subplotspec(stacked[c, r] if transpose else stacked[k, 0])
            ax.tick_params(labelleft=True, labelbottom=True)
        for ax in fig.axes:   # blank corners of the grid
            if all(ax is not c[0] for c in cells):
                ax.set_visible(False)
        fig.set_size_inches(PHONE_WIDTH_IN, panel * rows + extra)
        if not tight:
            for mappable, parents, label, shrink in bars:
                fig.colorbar(mappable, ax=parents if len(parents) > 1 else parents[0],
                             label=label, shrink=min(1.0, shrink))
            return True
        if not constrained:
            import warnings

            # a colour bar of several panels goes to their right: keep room for it
            right = 0.86 if any(len(p) > 1 for _, p, _, _ in bars) else 1.0
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                fig.tight_layout(rect=(0, 0, right, 1))
        for mappable, parents, label, shrink in bars:
            fig.colorbar(mappable, ax=parents if len(parents) > 1 else parents[0],
                         label=label, shrink=min(1.0, shrink))
        canvas = _draw_agg(fig, FIGURE_DPI)
        return _fits(fig, canvas.get_renderer())
    fig.set_size_inches(PHONE_WIDTH_IN, height * PHONE_WIDTH_IN / width)
    if not tight:
        return True
    if not constrained:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "not compatible with tight_layout": checked below
            fig.tight_layout()
    canvas = _draw_agg(fig, FIGURE_DPI)
    return _fits(fig, canvas.get_renderer())


def _data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def responsive_html(fig) -> str:
    """HTML of a page figure in two layouts: ``<picture>`` whose source for viewports up
    to :data:`PHONE_MAX_VIEWPORT` px is the phone layout (:func:`phone_layout`) and whose
    ``<img>`` is the figure as drawn.  Both PNGs carry their smallest text size
    (:func:`figure_png`).  When the phone layout does not fit, only the figure as drawn
    is given.  Changes ``fig`` (to its phone layout); the PNG as drawn is kept on it for
    the PNG formatter of :func:`use_book_figures`.
    """
    wide = figure_png(fig, FIGURE_DPI, close=False)
    fig._saf_book_png = wide
    img = f'<img src="{_data_uri(wide)}" alt="figure" class="saf-figure"/>'
    try:
        fits = phone_layout(fig)
    except Exception:  # a layout matplotlib cannot redo: the figure as drawn only
        fits = False
    if not fits:
        return f'<picture class="saf-figure">{img}</picture>'
    phone = figure_png(fig, FIGURE_DPI, close=False)
    return (f'<picture class="saf-figure"><source media="(max-width: {PHONE_MAX_VIEWPORT}px)"'
            f' srcset="{_data_uri(phone)}"/>{img}</picture>')


def use_book_figures(shell=None) -> None:
    """Show the figures of a notebook as the book's pages need them: PNGs at
    :data:`FIGURE_DPI` that carry their smallest text size (:func:`figure_png`), in two
    layouts, the one drawn and one for phones (:func:`responsive_html`).

    Call it in a notebook's set-up cell after ``import matplotlib.pyplot``: it replaces
    the PNG formatter that matplotlib's inline backend registers and adds an HTML one
    (the book shows the HTML; a consumer without HTML gets the PNG as drawn).  Outside
    IPython it does nothing.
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

    def png(fig):
        data = getattr(fig, "_saf_book_png", None) or figure_png(fig, FIGURE_DPI, close=False)
        return base64.b64encode(data).decode("ascii")

    shell.display_formatter.formatters["image/png"].for_type(Figure, png)
    shell.display_formatter.formatters["text/html"].for_type(Figure, responsive_html)
