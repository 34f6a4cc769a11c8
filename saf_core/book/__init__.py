"""Book plumbing, apart from the science API of :mod:`saf_core`.

* :mod:`saf_core.book.records` -- values a notebook records (``record``), glued into the
  prose and compared against the stored references by the regression tests.
* :mod:`saf_core.book.figures` -- page figures as PNGs carrying their smallest text
  size (``use_book_figures``, ``figure_png``), read by the book's legibility test.
* :mod:`saf_core.book.tables` -- result tables for readers: headers in words, rounding,
  a layout that fits a phone (``show_table``).
* :mod:`saf_core.book.fidelity` -- the study sizes of each notebook at the paper and the
  preview fidelity (``study_sizes``).
* :mod:`saf_core.book.widgets` -- sliders whose frames are drawn in advance, so they keep
  working in the static HTML (``frame_slider``, ``frame_grid``).
"""
from . import fidelity, figures, records, tables, widgets
from .fidelity import study_sizes
from .figures import figure_png, use_book_figures
from .records import record
from .tables import show_table
from .widgets import frame_grid, frame_slider

__all__ = ["fidelity", "figures", "records", "tables", "widgets", "record", "figure_png",
           "frame_grid", "frame_slider", "show_table", "study_sizes", "use_book_figures"]
