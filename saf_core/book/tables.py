"""Tables of the book's pages: words for headers, units, rounding, and a layout that fits.

A notebook shows a result table with :func:`show_table` instead of the bare
``DataFrame``: the reader gets column names in words (with units), numbers rounded to
what they can tell apart, lists and booleans written out, and no index unless it means
something.  The HTML is a plain ``<table>`` inside ``<div class="saf-table">``; the book's
style sheet (``tools/sphinx_ext/static/saf-book.css``) wraps long headers, lets a table
that is still wider than a phone scroll inside its box (with a shadow at the edge that
has more to show) and, with ``stack=True``, lays each row out as a small card on a phone.
"""
from __future__ import annotations

import math
from html import escape
from typing import Mapping

import numpy as np

#: How a float is written unless ``formats`` says otherwise: four significant digits.
DEFAULT_FORMAT = "{:.4g}"


def _is_missing(value) -> bool:
    return value is None or (isinstance(value, (float, np.floating)) and math.isnan(value))


def format_value(value, fmt: str | None = None) -> str:
    """Text of one table cell (not yet HTML-escaped).

    Booleans are "yes"/"no", missing numbers "–", lists and tuples their items joined by
    ", ", numbers formatted with ``fmt`` (default :data:`DEFAULT_FORMAT` for floats);
    ``fmt`` may also be a callable.

    Examples
    --------
    >>> from saf_core.book.tables import format_value
    >>> format_value(True), format_value(float("nan")), format_value([1, 2.5]), format_value(0.123456)
    ('yes', '–', '1, 2.5', '0.1235')
    >>> format_value(0.0213, "{:.1%}")
    '2.1%'
    """
    if callable(fmt):
        return str(fmt(value))
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    if _is_missing(value):
        return "–"
    if isinstance(value, (list, tuple, np.ndarray)):
        return ", ".join(format_value(v, fmt) for v in value)
    if isinstance(value, (float, np.floating)):
        return (fmt or DEFAULT_FORMAT).format(float(value))
    if isinstance(value, (int, np.integer)) and fmt:
        return fmt.format(int(value))
    return str(value)


class Table:
    """A rendered table: HTML for the book and JupyterLab, plain text elsewhere."""

    def __init__(self, header: list[str], rows: list[list[str]], *, stack: bool = False,
                 caption: str = ""):
        self.header, self.rows, self.stack, self.caption = header, rows, stack, caption

    def html(self) -> str:
        head = "".join(f"<th>{h}</th>" for h in self.header)
        body = "".join(
            "<tr>" + "".join(f'<td data-label="{escape(_plain(h))}">{c}</td>'
                             for h, c in zip(self.header, row)) + "</tr>"
            for row in self.rows)
        cls = "saf-table saf-table-stack" if self.stack else "saf-table"
        caption = f"<caption>{self.caption}</caption>" if self.caption else ""
        return (f'<div class="{cls}"><table>{caption}<thead><tr>{head}</tr></thead>'
                f"<tbody>{body}</tbody></table></div>")

    def _repr_html_(self) -> str:
        return self.html()

    def __repr__(self) -> str:
        widths = [max(len(_plain(h)), *(len(_plain(r[k])) for r in self.rows)) if self.rows
                  else len(_plain(h)) for k, h in enumerate(self.header)]
        lines = ["  ".join(_plain(h).ljust(w) for h, w in zip(self.header, widths))]
        lines += ["  ".join(_plain(c).ljust(w) for c, w in zip(row, widths)) for row in self.rows]
        return "\n".join(line.rstrip() for line in lines)


def _plain(html: str) -> str:
    import re

    from html import unescape

    return unescape(re.sub(r"<[^>]+>", "", str(html)))


def show_table(frame, names: Mapping[str, str] | None = None, *,
               formats: Mapping[str, object] | None = None, index: str | bool = False,
               columns=None, html_columns=(), stack: bool = False,
               caption: str = "", strict: bool = True) -> Table:
    """``frame`` (a pandas DataFrame or Series) as a table for readers.

    Parameters
    ----------
    frame : pandas.DataFrame or pandas.Series
        The data; a Series becomes a two-column table (its index and its values).
    names : mapping, optional
        ``{column: header}``: the header in words, with the unit in it where there is one
        (e.g. ``"share reaching mode 1"``, ``"amplitude A1 (m)"``).  Columns without an
        entry keep their name.
    formats : mapping, optional
        ``{column: format}``: a ``str.format`` pattern (``"{:.3f}"``, ``"{:.0%}"``) or a
        callable; floats default to :data:`DEFAULT_FORMAT`.
    index : bool or str
        Show the index as the first column (a string is its header).
    columns : sequence, optional
        The columns to show, in order (default all).
    html_columns : sequence
        Columns whose text is already HTML (links); the others are escaped.
    stack : bool
        On a phone, show every row as a card of "header: value" lines instead of a table
        wider than the screen.
    caption : str
        Caption above the table (HTML).
    strict : bool
        Refuse ``names`` and ``formats`` for columns the frame lacks (a typo); ``False``
        for shared dictionaries that cover several tables.

    Returns
    -------
    Table
        Displays as HTML in a notebook; ``.html()`` gives the markup.

    Examples
    --------
    >>> import pandas as pd
    >>> from saf_core.book.tables import show_table
    >>> df = pd.DataFrame({"q": [0.39, 3.4], "err": [1.2e-9, 3.0e-10], "ok": [True, False]})
    >>> t = show_table(df, {"q": "q", "err": "largest error", "ok": "agrees"},
    ...                formats={"err": "{:.0e}"})
    >>> print(repr(t))
    q     largest error  agrees
    0.39  1e-09          yes
    3.4   3e-10          no
    """
    import pandas as pd

    names, formats = dict(names or {}), dict(formats or {})
    if isinstance(frame, pd.Series):
        frame = frame.to_frame(name=frame.name if frame.name is not None else "value")
        index = index or True
    valid = set(frame.columns)
    if index:
        label = index if isinstance(index, str) else (frame.index.name or "")
        valid.add(label)
        frame = frame.reset_index(names=["__index__"])
        names.setdefault("__index__", names.get(label, label))
        formats.setdefault("__index__", formats.get(label))
        columns = ["__index__", *(columns if columns is not None else frame.columns[1:])]
    unknown = [c for c in (*names, *formats) if c not in valid and c != "__index__"]
    if unknown and strict:
        raise ValueError(f"`names`/`formats` name columns the frame lacks: {unknown}")
    columns = list(frame.columns if columns is None else columns)
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise ValueError(f"`columns` names columns the frame lacks: {missing}")
    header = [escape(str(names.get(c, c))) for c in columns]
    rows = []
    for _, row in frame.iterrows():
        cells = []
        for c in columns:
            text = format_value(row[c], formats.get(c))
            cells.append(text if c in html_columns else escape(text))
        rows.append(cells)
    return Table(header, rows, stack=stack, caption=caption)


# -- the simulated maps (saf_core.simulated_maps) -------------------------------------
#: Headers in words of the columns of a simulated-map store and of its re-simulation.
MAP_COLUMN_NAMES = {
    "code": "predicted code", "modes_reached": "modes reached",
    "missing": "stable but not reached", "extra": "unstable but reached",
    "reason": "reason", "probe_fraction": "runs that stay (per mode)",
    "efolds": "e-foldings of the instability in the time limit (per mode)",
    "resonance_margin": "distance of a frequency ratio from a harmonic",
    "amplitude_ratio": "amplitude / first-order A*",
    "stored": "modes reached (stored)", "fresh": "modes reached (again)",
    "max_fraction_change": "largest change of a fraction",
    "chain_rel_change": "largest change of the chain (relative)",
    "same_reason": "same reason",
}


def per_mode(text, percent: bool = False) -> str:
    """``"2:0.5;3:17.1"`` (a map store's per-mode column) as ``"mode 2: 0.5, mode 3: 17.1"``
    (values as percentages with ``percent``); empty stays empty.

    Examples
    --------
    >>> from saf_core.book.tables import per_mode
    >>> per_mode("2:0;3:0.5", percent=True), per_mode("1:14.4"), per_mode("")
    ('mode 2: 0%, mode 3: 50%', 'mode 1: 14.4', '')
    """
    if not isinstance(text, str) or not text:
        return ""
    parts = []
    for item in text.split(";"):
        mode, value = item.split(":")
        shown = f"{float(value):.0%}" if percent else f"{float(value):.3g}"
        parts.append(f"mode {mode}: {shown}")
    return ", ".join(parts)


MAP_COLUMN_FORMATS = {
    "probe_fraction": lambda v: per_mode(v, percent=True), "efolds": per_mode,
    "resonance_margin": "{:.1%}", "amplitude_ratio": "{:.2f}",
    "max_fraction_change": "{:.2f}", "chain_rel_change": "{:.1e}",
    "modes_reached": lambda v: str(v).replace(",", ", "),
}


def map_cells_table(frame, axes: Mapping[str, str], columns=None, **kwargs) -> Table:
    """Cells of a simulated map (or its re-simulation) as a table for readers: the two
    axes named by ``axes`` (``{"q1": "q₁", ...}``) first, then ``columns`` (default all
    of :data:`MAP_COLUMN_NAMES` the frame has), with headers in words and per-mode
    columns written out (:func:`per_mode`)."""
    columns = [c for c in (columns or MAP_COLUMN_NAMES) if c in frame.columns]
    return show_table(frame, {**MAP_COLUMN_NAMES, **axes}, formats=MAP_COLUMN_FORMATS,
                      columns=[*axes, *columns], strict=False, **kwargs)


def counts_table(counts: Mapping[str, int], what: str = "cells", key: str = "") -> Table:
    """A ``{name: count}`` mapping as a two-column table ("reason", "cells")."""
    import pandas as pd

    series = pd.Series(dict(counts), name=what).rename_axis(key)
    return show_table(series, index=key or True)
