"""Static sliders for the book: every frame drawn in advance, so they work in static HTML.

A static HTML page has no kernel, so a slider cannot call back into Python.
:func:`frame_slider` and :func:`frame_grid` therefore draw every frame in advance
(PNG bytes in ``ipywidgets.Image`` widgets inside an ``ipywidgets.Stack``) and link the
slider to the stack's ``selected_index`` with ``ipywidgets.jslink``.  The link runs in
the browser's widget manager, so moving the slider switches frames in the built book
exactly as it does in a live notebook.
"""
from __future__ import annotations

from typing import Callable, Sequence

from .figures import figure_png

#: Resolution of slider frames: small PNGs keep the pages light.
FRAME_DPI = 80


def _labels(values, fmt):
    labels = [fmt.format(v) for v in values]
    if len(set(labels)) != len(labels):
        raise ValueError(f"`fmt` {fmt!r} gives repeated slider labels {labels}")
    return labels


def _stack(frames: Sequence[bytes]):
    import ipywidgets as widgets

    images = [widgets.Image(value=png, format="png") for png in frames]
    return widgets.Stack(images, selected_index=0)


def frame_slider(values: Sequence, draw: Callable, *, description: str = "value",
                 fmt: str = "{:.3g}", initial: int = 0, dpi: int = FRAME_DPI):
    """A slider over ``values`` showing ``draw(value)``, precomputed so it works without a kernel.

    Parameters
    ----------
    values : sequence
        Parameter values, one frame each.
    draw : callable
        ``draw(value)`` returns a matplotlib figure (it is closed after rendering).
    description : str
        Slider label.
    fmt : str
        Format of the value shown next to the slider.
    initial : int
        Index of the frame shown first.
    dpi : int
        Resolution of the frames.

    Returns
    -------
    ipywidgets.VBox
        Slider on top of the frame stack; ``.children == (slider, stack)`` and
        ``.links`` holds the browser-side link between them.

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
    >>> slider, stack = box.children
    >>> len(stack.children), slider.index
    (3, 0)
    """
    import ipywidgets as widgets

    values = list(values)
    if not values:
        raise ValueError("`values` must not be empty")
    if not 0 <= initial < len(values):
        raise ValueError(f"`initial` must index `values` (0..{len(values) - 1}), got {initial}")
    stack = _stack([figure_png(draw(v), dpi) for v in values])
    slider = widgets.SelectionSlider(
        options=list(zip(_labels(values, fmt), range(len(values)))),
        index=initial, description=description, continuous_update=True,
        layout=widgets.Layout(width="100%", max_width="28em"), style={"description_width": "initial"})
    stack.selected_index = initial
    box = widgets.VBox([slider, stack])
    box.links = [widgets.jslink((slider, "index"), (stack, "selected_index"))]
    return box


def frame_grid(values1: Sequence, values2: Sequence, draw: Callable, *,
               descriptions: tuple[str, str] = ("x", "y"), fmt: str = "{:.3g}",
               initial: tuple[int, int] = (0, 0), dpi: int = FRAME_DPI):
    """Two sliders over a grid of precomputed frames ``draw(v1, v2)``.

    The first slider selects a row of an outer stack; every row is an inner stack whose
    index is linked to the second slider, so both links run client-side.

    Returns
    -------
    ipywidgets.VBox
        ``.children == (slider1, slider2, outer_stack)``; ``.links`` holds the
        browser-side links (one per row, then the outer one).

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
    >>> s1, s2, outer = box.children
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
        sliders.append(widgets.SelectionSlider(
            options=list(zip(_labels(vals, fmt), range(len(vals)))), index=start,
            description=desc, layout=widgets.Layout(width="100%", max_width="28em"),
            style={"description_width": "initial"}))
    rows, links = [], []
    for v1 in values1:
        row = _stack([figure_png(draw(v1, v2), dpi) for v2 in values2])
        row.selected_index = j0
        links.append(widgets.jslink((sliders[1], "index"), (row, "selected_index")))
        rows.append(row)
    outer = widgets.Stack(rows, selected_index=i0)
    links.append(widgets.jslink((sliders[0], "index"), (outer, "selected_index")))
    box = widgets.VBox([sliders[0], sliders[1], outer])
    box.links = links
    return box


# -- Fig 1: the model -------------------------------------------------------------
