"""Parameter sweeps: a per-point study over a grid, on any executor, resumable.

A sweep maps ``study(*build(point))`` over points such as ``(q1, q2)`` (sign forcing,
Figs. 4, 6, 9) or ``(q~2, q~4)`` (Heaviside forcing, Fig. 8).  Each finished point
becomes one row of a store (Parquet or CSV) that is rewritten atomically after every
point (temporary file + :func:`os.replace`), so an interrupted sweep loses nothing
and, run again with the same store, computes only the missing points.

``executor`` is any :class:`concurrent.futures.Executor` (the default is a local
process pool); a ``dask.distributed.Client`` is accepted too (its
``get_executor()`` is used), which runs the points on a cluster.  ``build`` and
``study`` must then be picklable -- the callables below are.
"""
from __future__ import annotations

import math
import os
import tempfile
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._executor import executor_for
from ._validation import as_count
from .basins import basin_fractions
from .chain import Chain
from .critical import stability_code
from .forcing import HeavisideForcing, SignForcing

STORE_SUFFIXES = (".parquet", ".pq", ".csv")
#: Text columns of the built-in studies (kept as text when a CSV store is read back).
TEXT_COLUMNS = ("code", "modes_reached", "error")


# -- builders ---------------------------------------------------------------------
@dataclass(frozen=True)
class ChainFromQ:
    """Builder: ``point -> (Chain.from_q(point, beta), SignForcing(eps))`` for a point
    ``(q1, .., q_{n-1})`` of a sweep.

    ``design`` holds extra keyword arguments of :func:`saf_core.design.design_for_q`.

    Examples
    --------
    >>> from saf_core.sweeps import ChainFromQ
    >>> ch, forcing = ChainFromQ(beta=0.02, eps=0.02)((0.5,))
    >>> round(float(ch.q[0]), 10), forcing.eps
    (0.5, 0.02)
    """

    beta: float = 0.02
    eps: float = 0.02
    design: dict = field(default_factory=dict)

    def names(self, k):
        return tuple(f"q{i + 1}" for i in range(k))

    def __call__(self, point):
        return Chain.from_q(tuple(point), beta=self.beta, **self.design), SignForcing(self.eps)


@dataclass(frozen=True)
class ChainFromQTilde:
    """Builder: ``point -> (chain, HeavisideForcing)``, a chain whose ``q~`` at the 1-based ``modes`` equal the point and
    whose other entries stay free (below 1, as for Fig. 8: ``n=4, modes=(2, 4)``)."""

    n: int = 4
    modes: tuple = (2, 4)
    eps: float = 0.05
    beta: float = 0.02
    x0: float = 0.03
    design: dict = field(default_factory=dict)

    def names(self, k):
        return tuple(f"qt{m}" for m in self.modes)

    def __call__(self, point):
        point = tuple(point)
        if len(point) != len(self.modes):
            raise ValueError(f"`point` must have {len(self.modes)} entries, got {point}")
        targets = [None] * self.n
        for m, value in zip(self.modes, point):
            targets[m - 1] = value
        ch = Chain.from_q_tilde(targets, eps=self.eps, beta=self.beta, **self.design)
        return ch, HeavisideForcing(self.eps, self.x0)


# -- studies ----------------------------------------------------------------------------
@dataclass(frozen=True)
class BasinStudy:
    """Per-point basin study: stability code, fractions and standard errors per label.

    Keyword arguments of :func:`saf_core.basins.basin_fractions` go in ``options``;
    inside a sweep each point runs single-threaded (the sweep spreads the points).
    """

    n_ics: int = 200
    seed: int = 0
    options: dict = field(default_factory=dict)

    def __call__(self, ch, forcing) -> dict:
        options = {"n_workers": 1, "progress": False, **self.options}
        bf = basin_fractions(ch, forcing, n_ics=self.n_ics, seed=self.seed, **options)
        row = {"code": stability_code(ch, forcing), "n_ics": bf.n_ics,
               "modes_reached": ",".join(str(k) for k in bf.modes_reached)}
        for label in sorted(bf.counts):
            name = {-1: "diverged", 0: "other"}.get(label, f"mode{label}")
            row[f"f_{name}"] = bf.fractions[label]
            row[f"se_{name}"] = bf.stderr[label]
        return row


@dataclass(frozen=True)
class CodeStudy:
    """Cheap per-point study: the predicted stability code and the modal data."""

    def __call__(self, ch, forcing) -> dict:
        row = {"code": stability_code(ch, forcing)}
        row.update({f"omega{i + 1}": float(w) for i, w in enumerate(ch.omega)})
        return row


def _evaluate(point, build, study) -> dict:
    """One point: ``study(*build(point))``; an unreachable point (ValueError, e.g. a
    DesignError) becomes a row with its message, so it is not retried forever."""
    try:
        ch, forcing = build(point)
    except ValueError as exc:
        return {"error": str(exc)}
    row = dict(study(ch, forcing))
    row["error"] = ""
    return row


# -- store ------------------------------------------------------------------------------
def _store_path(store):
    if store is None:
        return None
    path = Path(store)
    if path.suffix.lower() not in STORE_SUFFIXES:
        raise ValueError(f"`store` must end in one of {STORE_SUFFIXES}, got {str(store)!r}")
    return path


def read_store(store):
    """The rows of a sweep store as a DataFrame (empty if the file does not exist)."""
    import pandas as pd

    path = _store_path(store)
    if path is None or not path.exists():
        return pd.DataFrame()
    if path.suffix.lower() == ".csv":
        frame = pd.read_csv(path, dtype={c: str for c in TEXT_COLUMNS})
    else:
        frame = pd.read_parquet(path)
    for c in TEXT_COLUMNS:
        if c in frame.columns:
            frame[c] = frame[c].fillna("").astype(str)
    return frame


def _write_store(frame, path: Path):
    """Write atomically: a temporary file in the same folder, then os.replace."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        if path.suffix.lower() == ".csv":
            frame.to_csv(tmp, index=False)
        else:
            frame.to_parquet(tmp, index=False)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def _as_points(points):
    out = []
    for p in points:
        tup = tuple(np.atleast_1d(np.asarray(p, dtype=float)).tolist())
        if not tup or not all(math.isfinite(v) for v in tup):
            raise ValueError(f"`points` must hold finite numbers, got {p!r}")
        out.append(tup)
    if not out:
        raise ValueError("`points` is empty")
    if len({len(p) for p in out}) != 1:
        raise ValueError("`points` must all have the same number of coordinates")
    return out


def sweep(points, build, study=None, *, names=None, executor: Executor | None = None,
          n_workers: int | None = None, store="results.parquet", progress: bool = True):
    """Run ``study(*build(point))`` for every point; one row per point in ``store``.

    Parameters
    ----------
    points : iterable of float or sequence of float
        The grid, e.g. ``[(q1, q2), ...]``.
    build : callable
        ``point -> (chain, forcing)``, e.g. :class:`ChainFromQ` or :class:`ChainFromQTilde`.
        A ``ValueError`` (such as an unreachable design) is recorded in the row's
        ``error`` column.
    study : callable, optional
        ``(chain, forcing) -> dict`` of scalars; default :class:`BasinStudy`.
    names : sequence of str, optional
        Column names of the point coordinates (default from ``build.names`` or
        ``p1, p2, ..``).
    executor : concurrent.futures.Executor or dask.distributed.Client, optional
        Default: a local :class:`~concurrent.futures.ProcessPoolExecutor` with
        ``n_workers`` (default ``os.cpu_count()``) processes.
    store : str or path or None
        ``.parquet``/``.pq`` or ``.csv`` file.  Points already in it are not recomputed;
        it is rewritten atomically after each finished point.  None: keep nothing.
    progress : bool
        tqdm progress bar over points.

    Returns
    -------
    pandas.DataFrame
        All rows (previously stored and new), in the order of ``points``.

    Examples
    --------
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> from saf_core.sweeps import sweep, ChainFromQ, CodeStudy
    >>> with ThreadPoolExecutor(1) as pool:
    ...     df = sweep([(0.3,), (1.0,), (3.0,)], ChainFromQ(), CodeStudy(), executor=pool,
    ...                store=None, progress=False)
    >>> df["code"].tolist()
    ['SU', 'SS', 'US']
    """
    import pandas as pd
    from tqdm.auto import tqdm

    pts = _as_points(points)
    if not callable(build):
        raise ValueError("`build` must be callable: point -> (chain, forcing)")
    study = BasinStudy() if study is None else study
    if not callable(study):
        raise ValueError("`study` must be callable: (chain, forcing) -> dict")
    k = len(pts[0])
    if names is None:
        names = build.names(k) if hasattr(build, "names") else tuple(f"p{i + 1}" for i in range(k))
    names = tuple(str(n) for n in names)
    if len(names) != k or len(set(names)) != k:
        raise ValueError(f"`names` must be {k} distinct column names, got {names}")
    path = _store_path(store)
    done = read_store(path)
    rows = {}
    if not done.empty:
        missing = [n for n in names if n not in done.columns]
        if missing:
            raise ValueError(f"`store` {str(path)!r} has no columns {missing}: another sweep?")
        for rec in done.to_dict("records"):
            rows[tuple(float(rec[n]) for n in names)] = rec
    todo = [p for p in dict.fromkeys(pts) if p not in rows]

    def frame():
        ordered = [rows[p] for p in dict.fromkeys(pts + list(rows)) if p in rows]
        return pd.DataFrame(ordered)

    if todo:
        if n_workers is not None:
            n_workers = as_count(n_workers, "n_workers")
        futures = {}
        with executor_for(executor, ProcessPoolExecutor, n_workers or os.cpu_count() or 1) as pool:
            try:
                futures = {pool.submit(_evaluate, p, build, study): p for p in todo}
                with tqdm(total=len(pts), initial=len(pts) - len(todo), unit="point",
                          disable=not progress, desc="sweep") as bar:
                    for fut in as_completed(futures):
                        p = futures[fut]
                        row = fut.result()
                        rows[p] = {**dict(zip(names, p)), **row}
                        if path is not None:
                            _write_store(frame(), path)
                        bar.update(1)
            finally:
                for fut in futures:
                    fut.cancel()
    return frame().reset_index(drop=True)
