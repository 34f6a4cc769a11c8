"""Book sliders: precomputed frames in static HTML, recomputed frames in a live kernel.

A static HTML page has no kernel, so a slider cannot call back into Python.
:func:`frame_slider` and :func:`frame_grid` therefore draw every frame in advance
(PNG bytes in ``ipywidgets.Image`` widgets inside an ``ipywidgets.Stack``) and link the
slider to the stack's ``selected_index`` with ``ipywidgets.jslink``.  The link runs in
the browser's widget manager, so moving the slider switches frames in the built book
exactly as it does in a live notebook.  The exported widget state is just these frames
and links: nothing else is needed offline.  All frames of a slider share one layout and
one image size (:class:`~saf_core.book.figures.FrameLayout`), so ``draw`` should not
call ``tight_layout`` itself: the first frame's tight layout is kept for the others.

Every frame is drawn twice from the same figure: as drawn, and laid out for a phone
(``FrameLayout(phone=True)``: panels stacked, text the same size in points and so
larger against the width, as the page figures' :func:`~saf_core.book.figures.responsive_html`
does).  The two stacks of frames follow the same slider; a ``<style>`` in the widget
shows the phone stack only below
:data:`~saf_core.book.figures.PHONE_MAX_VIEWPORT` px and the other one only above, so
each reader sees one layout and one image size whatever the slider's position.

In a live kernel (``make lab``) the same sliders also carry a Python observer, which only
a kernel can run.  The first time the reader moves a slider, the observer learns it is
live: it unlinks the precomputed stack, refines the slider to a fine grid over the same
range (``live_values``) and from then on draws the frame afresh, by calling ``draw`` (and
so ``saf_core``), at whatever value the reader picks.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from .figures import PHONE_MAX_VIEWPORT, FrameLayout, figure_png  # noqa: F401 (figure_png: re-export)

#: Resolution of slider frames: small PNGs keep the pages light.
FRAME_DPI = 80

#: CSS classes of the two stacks of frames: as drawn (wide screens) and for phones.
WIDE_CLASS, PHONE_CLASS = "saf-frames-wide", "saf-frames-phone"
#: The rule that shows one of the two stacks, by viewport width.
FRAMES_CSS = (f"@media (max-width: {PHONE_MAX_VIEWPORT}px) {{ .{WIDE_CLASS} {{ display: none !important; }} }}"
              f" @media (min-width: {PHONE_MAX_VIEWPORT + 1}px) {{ .{PHONE_CLASS} {{ display: none !important; }} }}")


def _labels(values, fmt):
    labels = [fmt.format(v) for v in values]
    if len(set(labels)) != len(labels):
        raise ValueError(f"`fmt` {fmt!r} gives repeated slider labels {labels}")
    return labels


#: Number of points of the default live grid over a slider's range.
LIVE_POINTS = 121

#: Slider width: fits a 390 px phone screen and the desktop column.
SLIDER_LAYOUT = {"width": "100%", "max_width": "22em"}


def _live_grid(values, fmt, live_values):
    """The fine grid a live slider steps through: ``live_values`` or a default over the range.

    Every value is rounded to what its label shows, so the frame drawn is the one named.
    """
    if live_values is None:
        lo, hi = min(values), max(values)
        live_values = np.concatenate([np.linspace(lo, hi, LIVE_POINTS), values])
    grid = {}
    for v in sorted(float(v) for v in live_values):
        grid.setdefault(fmt.format(v), float(fmt.format(v)))
    if len(grid) < 2:
        raise ValueError(f"`live_values` give fewer than two distinct labels with `fmt` {fmt!r}")
    return list(grid.items())


def _nearest(grid, value):
    return int(np.argmin([abs(v - value) for _, v in grid]))


def _go_live_on_first_move(box, sliders, values, grids, draw):
    """Arm the sliders so the first move (possible only in a live kernel) switches to live frames.

    The children after the sliders (the precomputed stacks and their style) are replaced
    by one ``Image`` that is
    redrawn from ``draw(*slider values)`` on every change, in the layout of the
    precomputed frames (``box.frame_layout``).
    """
    import ipywidgets as widgets

    state = {"live": False}
    live_image = widgets.Image(format="png", layout=widgets.Layout(max_width="100%"))

    def redraw(_change=None):
        current = [grid_k[s.index][1] for s, grid_k in zip(sliders, grids)]
        live_image.value = box.frame_layout.png(draw(*current))
        box.live_values = tuple(current)

    def first_move(change):
        if state["live"]:
            return
        state["live"] = True
        picked = [vals[s.index] for s, vals in zip(sliders, values)]
        for link in box.links:
            link.unlink()
        for s in sliders:
            s.unobserve(first_move, "index")
        for s, grid_k, v in zip(sliders, grids, picked):
            s.continuous_update = False  # one redraw per release, not per pixel dragged
            s.options = [(label, k) for k, (label, _) in enumerate(grid_k)]
            s.index = _nearest(grid_k, v)
        box.children = (*box.children[:len(sliders)], live_image)
        redraw()
        for s in sliders:
            s.observe(redraw, "index")

    for s in sliders:
        s.observe(first_move, "index")


def _slider(values, fmt, description, initial):
    import ipywidgets as widgets

    return widgets.SelectionSlider(
        options=list(zip(_labels(values, fmt), range(len(values)))), index=initial,
        description=description, continuous_update=True,
        layout=widgets.Layout(**SLIDER_LAYOUT), style={"description_width": "initial"})


def _stack(frames: Sequence[bytes], css_class: str | None = None):
    import ipywidgets as widgets

    images = [widgets.Image(value=png, format="png", layout=widgets.Layout(max_width="100%"))
              for png in frames]
    stack = widgets.Stack(images, selected_index=0)
    if css_class:
        stack.add_class(css_class)
    return stack


def _style():
    """A hidden HTML widget whose ``<style>`` shows one stack of frames per viewport."""
    import ipywidgets as widgets

    return widgets.HTML(value=f"<style>{FRAMES_CSS}</style>", layout=widgets.Layout(display="none"))


def _frames(wide, phone, fig):
    """``(png as drawn, png for phones or None)`` of one frame's figure."""
    png = wide.png(fig, close=phone is None)
    return png, (phone.png(fig) if phone is not None else None)


def frame_slider(values: Sequence, draw: Callable, *, description: str = "value",
                 fmt: str = "{:.3g}", initial: int = 0, dpi: int = FRAME_DPI,
                 live: bool = True, live_values: Sequence | None = None, phone: bool = True):
    """A slider over ``values`` showing ``draw(value)``: precomputed offline, recomputed live.

    Parameters
    ----------
    values : sequence
        Parameter values, one frame each.
    draw : callable
        ``draw(value)`` returns a matplotlib figure (it is closed after rendering); it
        need not lay it out (see :class:`~saf_core.book.figures.FrameLayout`).
    description : str
        Slider label.
    fmt : str
        Format of the value shown next to the slider.
    initial : int
        Index of the frame shown first.
    dpi : int
        Resolution of the frames.
    live : bool
        Arm the slider for a live kernel: on the reader's first move the slider switches
        to ``live_values`` and every move redraws ``draw(value)`` (see the module notes).
    live_values : sequence, optional
        The live grid; by default 121 points over ``values``' range plus
        ``values`` themselves, each rounded to its label.
    phone : bool
        Also draw every frame laid out for a phone, shown instead below
        :data:`~saf_core.book.figures.PHONE_MAX_VIEWPORT` px (see the module notes).

    Returns
    -------
    ipywidgets.VBox
        Slider on top of the frame stack; ``.children == (slider, stack, phone_stack,
        style)`` (``(slider, stack)`` with ``phone=False``) and ``.links`` holds the
        browser-side links between them, ``.frame_layout`` and ``.phone_layout`` the
        :class:`~saf_core.book.figures.FrameLayout` of the frames.  Once live,
        ``.children == (slider, image)`` and ``.live_values`` is the value drawn.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from saf_core.book.widgets import frame_slider
    >>> def draw(k):
    ...     fig, ax = plt.subplots(figsize=(1, 1))
    ...     ax.plot([0, 1], [0, k])
    ...     return fig
    >>> box = frame_slider([1, 2, 3], draw, description="k")
    >>> slider, stack, phone_stack, style = box.children
    >>> len(stack.children), slider.index
    (3, 0)
    >>> slider.index = 1                     # a reader's move: only a live kernel sees it
    >>> slider.label = "2.5"                 # now any value of the live grid
    >>> box.live_values, box.children[1] is stack
    ((2.5,), False)
    """
    import ipywidgets as widgets

    values = list(values)
    if not values:
        raise ValueError("`values` must not be empty")
    if not 0 <= initial < len(values):
        raise ValueError(f"`initial` must index `values` (0..{len(values) - 1}), got {initial}")
    layout, phone_layout = FrameLayout(dpi), (FrameLayout(dpi, phone=True) if phone else None)
    pngs = [_frames(layout, phone_layout, draw(v)) for v in values]
    stacks = [_stack([w for w, _ in pngs], WIDE_CLASS if phone else None)]
    if phone:
        stacks.append(_stack([p for _, p in pngs], PHONE_CLASS))
    slider = _slider(values, fmt, description, initial)
    for stack in stacks:
        stack.selected_index = initial
    box = widgets.VBox([slider, *stacks, *([_style()] if phone else [])])
    box.links = [widgets.jslink((slider, "index"), (stack, "selected_index")) for stack in stacks]
    box.frame_layout, box.phone_layout = layout, phone_layout
    if live:
        _go_live_on_first_move(box, [slider], [values], [_live_grid(values, fmt, live_values)],
                               draw)
    return box


def frame_grid(values1: Sequence, values2: Sequence, draw: Callable, *,
               descriptions: tuple[str, str] = ("x", "y"), fmt: str = "{:.3g}",
               initial: tuple[int, int] = (0, 0), dpi: int = FRAME_DPI,
               live: bool = True, live_values: tuple[Sequence, Sequence] | None = None,
               phone: bool = True):
    """Two sliders over a grid of precomputed frames ``draw(v1, v2)``, recomputed live.

    The first slider selects a row of an outer stack; every row is an inner stack whose
    index is linked to the second slider, so both links run client-side.  ``live``,
    ``live_values`` (a pair of grids) and ``phone`` work as in :func:`frame_slider`.

    Returns
    -------
    ipywidgets.VBox
        ``.children == (slider1, slider2, outer_stack, phone_outer_stack, style)``
        (``(slider1, slider2, outer_stack)`` with ``phone=False``); ``.links`` holds the
        browser-side links (per stack of rows: one per row, then the outer one),
        ``.frame_layout`` and ``.phone_layout`` the layouts of the frames.

    Examples
    --------
    >>> import matplotlib
    >>> matplotlib.use("Agg")
    >>> import matplotlib.pyplot as plt
    >>> from saf_core.book.widgets import frame_grid
    >>> def draw(a, b):
    ...     fig, ax = plt.subplots(figsize=(1, 1))
    ...     ax.plot([a, b])
    ...     return fig
    >>> box = frame_grid([1, 2], [3, 4, 5], draw)
    >>> s1, s2, outer, phone_outer, style = box.children
    >>> len(outer.children), len(outer.children[0].children)
    (2, 3)
    """
    import ipywidgets as widgets

    values1, values2 = list(values1), list(values2)
    if not values1 or not values2:
        raise ValueError("`values1` and `values2` must not be empty")
    i0, j0 = initial
    sliders = []
    for vals, desc, start in ((values1, descriptions[0], i0), (values2, descriptions[1], j0)):
        if not 0 <= start < len(vals):
            raise ValueError(f"`initial` must index the values, got {initial}")
        sliders.append(_slider(vals, fmt, desc, start))
    layout, phone_layout = FrameLayout(dpi), (FrameLayout(dpi, phone=True) if phone else None)
    pngs = [[_frames(layout, phone_layout, draw(v1, v2)) for v2 in values2] for v1 in values1]
    kinds = [(0, WIDE_CLASS if phone else None)] + ([(1, PHONE_CLASS)] if phone else [])
    outers, links = [], []
    for kind, css_class in kinds:
        rows = []
        for row_pngs in pngs:
            row = _stack([pair[kind] for pair in row_pngs])
            row.selected_index = j0
            links.append(widgets.jslink((sliders[1], "index"), (row, "selected_index")))
            rows.append(row)
        outer = widgets.Stack(rows, selected_index=i0)
        if css_class:
            outer.add_class(css_class)
        links.append(widgets.jslink((sliders[0], "index"), (outer, "selected_index")))
        outers.append(outer)
    box = widgets.VBox([sliders[0], sliders[1], *outers, *([_style()] if phone else [])])
    box.links = links
    box.frame_layout, box.phone_layout = layout, phone_layout
    if live:
        fine = live_values or (None, None)
        _go_live_on_first_move(box, sliders, [values1, values2],
                               [_live_grid(values1, fmt, fine[0]), _live_grid(values2, fmt, fine[1])],
                               draw)
    return box


# -- Fig 1: the model -------------------------------------------------------------
