"""Book plumbing, apart from the science API of :mod:`saf_core`.

* :mod:`saf_core.book.records` -- values a notebook records (``record``), glued into the
  prose and compared against the stored references by the regression tests.
* :mod:`saf_core.book.figures` -- page figures as PNGs carrying their smallest text
  size (``use_book_figures``, ``figure_png``), read by the book's legibility test.
* :mod:`saf_core.book.widgets` -- sliders whose frames are drawn in advance, so they keep
  working in the static HTML (``frame_slider``, ``frame_grid``).
"""
from . import figures, records, widgets
from .figures import figure_png, use_book_figures
from .records import record
from .widgets import frame_grid, frame_slider

__all__ = ["figures", "records", "widgets", "record", "figure_png", "frame_grid", "frame_slider",
           "use_book_figures"]
