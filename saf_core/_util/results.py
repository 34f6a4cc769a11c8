"""The one tuple-of-results type: an immutable sequence of result records with a table view."""
from __future__ import annotations


class Results(tuple):
    """An immutable sequence of result records (frozen dataclasses with ``as_row()``).

    It behaves as a tuple; concatenating it with another sequence gives the same kind of
    sequence again, and :meth:`to_frame` makes a table of it.  What
    :meth:`saf_core.ResonantSlowFlow.locked_points` and :func:`saf_core.near_resonances`
    return; :class:`saf_core.CriticalPoints` is one that holds critical points only.

    Examples
    --------
    >>> from dataclasses import dataclass
    >>> @dataclass(frozen=True)
    ... class Row:
    ...     x: int
    ...     def as_row(self):
    ...         return {"x": self.x}
    >>> rows = Results([Row(1)]) + [Row(2)]
    >>> type(rows).__name__, rows.to_frame()["x"].tolist()
    ('Results', [1, 2])
    """

    __slots__ = ()

    def __add__(self, other):
        return type(self)(tuple(self) + tuple(other))

    def __radd__(self, other):
        return type(self)(tuple(other) + tuple(self))

    def __repr__(self) -> str:
        return f"{type(self).__name__}({list(self)!r})"

    def to_frame(self):
        """Table (pandas DataFrame), one row per record (its ``as_row()``)."""
        import pandas as pd

        return pd.DataFrame([item.as_row() for item in self])
