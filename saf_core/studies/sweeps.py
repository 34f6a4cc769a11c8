"""Parameter sweeps: a per-point study over a grid, on any executor, resumable.

A sweep maps ``study(*build(point))`` over points such as ``(q1, q2)`` (sign forcing,
Figs. 4, 6, 9) or ``(q~2, q~4)`` (Heaviside forcing, Fig. 8).  Each finished point
becomes one row of a store (Parquet or CSV) that is rewritten atomically after every
point (temporary file + :func:`os.replace`), so an interrupted sweep loses nothing
and, run again with the same store, computes only the missing points.

``executor`` is any :class:`concurrent.futures.Executor` (the default is a local
process pool) or a ``dask.distributed.Client``, which runs the points on a cluster in
batches, its workers checked and warmed first (``saf_core.studies.cluster``; the client
writes the store, once per finished batch).  ``build`` and ``study`` must then be
picklable -- the callables below are.
"""
from __future__ import annotations

import dataclasses
import inspect
import math
import os
from collections.abc import Mapping
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from functools import partial

import numpy as np

from ..simulation.basins import BasinSettings, basin_fractions
from ..simulation.labellers import LockedCycleLabeller
from ..simulation.mixed_modes import MIXED
from ..design.targets import check_design_options, design_for_q, design_for_q_tilde
from ..resonance.screen import stability_code
from ..model.forcing import HeavisideForcing, SignForcing

from .._util.executor import executor_for
from .cluster import is_dask_client, run_on_cluster
from .store import (StoreError, StoreLock, identity_differences, jsonable,
                     read_store_with_identity, remove_stale_temporaries, store_path, write_store)
# A sweep's results are read back with ``read_store``: part of this module's public API.
from .store import read_store  # noqa: F401
from .._util.validation import (ArgumentTypeError, as_bool, as_finite_scalar, as_int,
                          as_positive_scalar, as_positive_vector, as_seed)

#: Result columns every sweep row has; point names must differ from them.
RESERVED_COLUMNS = ("error",)


#: Largest chain the builders design (the design search grows quickly with ``n``).
MAX_MASSES = 12


def _design_options(options, design):
    """``options`` must be keyword arguments the design function ``design`` accepts."""
    design_name = design.__name__
    if not isinstance(options, Mapping):
        raise ArgumentTypeError(f"`design` must be a dict of {design_name} options, "
                                f"got {options!r}")
    accepted = set(inspect.signature(design).parameters) - {
        "q", "q_tilde", "beta", "eps"}
    unknown = sorted(set(options) - accepted)
    if unknown:
        raise ValueError(f"`design` has unknown {design_name} options {unknown}; "
                         f"accepted: {sorted(accepted)}")
    check_design_options(options)
    return dict(options)


# -- builders ---------------------------------------------------------------------
@dataclass(frozen=True)
class ChainFromQ:
    """Build ``(design_for_q(point, beta), SignForcing(eps))`` for a point ``(q1, .., q_{n-1})``.

    ``design`` holds extra keyword arguments of :func:`saf_core.design.targets.design_for_q`.

    Examples
    --------
    >>> from saf_core.studies.sweeps import ChainFromQ
    >>> ch, forcing = ChainFromQ(beta=0.02, eps=0.02)((0.5,))
    >>> round(float(ch.q[0]), 10), forcing.eps
    (0.5, 0.02)
    """

    beta: float = 0.02
    eps: float = 0.02
    design: dict = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "beta", as_positive_scalar(self.beta, "beta"))
        object.__setattr__(self, "eps", as_positive_scalar(self.eps, "eps"))
        object.__setattr__(self, "design", _design_options(self.design, design_for_q))

    def names(self, k):
        """Column names of a point of ``k`` coordinates: ``q1..qk``."""
        return tuple(f"q{i + 1}" for i in range(k))

    def check_point(self, point):
        """Refuse a point that no chain can have (before any work is done)."""
        as_positive_vector(point, "q")

    def __call__(self, point):
        return design_for_q(tuple(point), beta=self.beta, **self.design), SignForcing(self.eps)


@dataclass(frozen=True)
class ChainFromQTilde:
    """Build a Heaviside chain whose ``q~`` at the 1-based ``modes`` equal the point and
    whose other entries stay free (below 1, as for Fig. 8: ``n=4, modes=(2, 4)``)."""

    n: int = 4
    modes: tuple = (2, 4)
    eps: float = 0.05
    beta: float = 0.02
    x0: float = 0.03
    design: dict = field(default_factory=dict)

    def __post_init__(self):
        n = as_int(self.n, "n", minimum=1, maximum=MAX_MASSES)
        try:
            modes = tuple(self.modes)
        except TypeError:
            raise ArgumentTypeError(f"`modes` must be a sequence of mode numbers, "
                                    f"got {self.modes!r}") from None
        modes = tuple(as_int(m, "modes", minimum=1, maximum=n) for m in modes)
        if not modes or len(set(modes)) != len(modes):
            raise ValueError(f"`modes` must be distinct mode numbers in 1..{n}, got {modes}")
        object.__setattr__(self, "n", n)
        object.__setattr__(self, "modes", modes)
        object.__setattr__(self, "eps", as_positive_scalar(self.eps, "eps"))
        object.__setattr__(self, "beta", as_positive_scalar(self.beta, "beta"))
        object.__setattr__(self, "x0", as_finite_scalar(self.x0, "x0"))
        object.__setattr__(self, "design", _design_options(self.design, design_for_q_tilde))

    def names(self, k):
        """Column names of a point: ``qt<m>`` for each prescribed mode ``m`` (the names the stores
        keep)."""
        return tuple(f"qt{m}" for m in self.modes)

    def check_point(self, point):
        """Refuse a point that no chain can have (before any work is done)."""
        as_positive_vector(point, "q_tilde", length=len(self.modes))

    def __call__(self, point):
        point = tuple(point)
        if len(point) != len(self.modes):
            raise ValueError(f"`point` must have {len(self.modes)} entries, got {point}")
        targets = [None] * self.n
        for m, value in zip(self.modes, point):
            targets[m - 1] = value
        ch = design_for_q_tilde(targets, eps=self.eps, beta=self.beta, **self.design)
        return ch, HeavisideForcing(self.eps, self.x0)


# -- studies ----------------------------------------------------------------------------
#: Keys of a basin study's ``options`` that set its :class:`~saf_core.BasinSettings` (the
#: sample size and seed are the study's own fields).
RUN_OPTIONS = tuple(f.name for f in dataclasses.fields(BasinSettings)
                    if f.name not in ("n_ics", "seed"))
#: Keys of a basin study's ``options`` that set the tolerances of its labeller
#: (:class:`~saf_core.LockedCycleLabeller`).
LABELLER_OPTIONS = ("amp_rtol", "freq_rtol", "other_factor")
#: Every key a basin study's ``options`` may hold: run settings, labeller tolerances, and
#: the threads and progress bar of one point (1 and off by default: a sweep spreads the
#: points, not the initial conditions).
STUDY_OPTIONS = RUN_OPTIONS + LABELLER_OPTIONS + ("n_workers", "progress")


def check_study_options(options) -> dict:
    """``options`` of a basin study: a dict whose keys are in :data:`STUDY_OPTIONS`."""
    if not isinstance(options, Mapping):
        raise ArgumentTypeError(f"`options` must be a dict of basin study options, "
                                f"got {options!r}")
    unknown = sorted(set(options) - set(STUDY_OPTIONS))
    if unknown:
        raise ValueError(f"`options` has unknown basin study options {unknown}; "
                         f"accepted: {list(STUDY_OPTIONS)}")
    return dict(options)


def study_basins(chain, forcing, options, ics=None, *, n_ics: int = 1, seed: int = 0,
                 **changes):
    """:func:`~saf_core.basin_fractions` of one point of a basin study.

    ``options`` (see :data:`STUDY_OPTIONS`), updated by ``changes``, give the
    :class:`~saf_core.BasinSettings` (with ``n_ics`` and ``seed`` when ``ics`` is None)
    and the tolerances of the :class:`~saf_core.LockedCycleLabeller`; the point runs on
    ``options["n_workers"]`` threads (default 1) without a progress bar by default.
    """
    options = {**check_study_options(options), **changes}
    sample = {"n_ics": n_ics, "seed": seed} if ics is None else {}
    settings = BasinSettings(**sample, **{k: options[k] for k in RUN_OPTIONS if k in options})
    labeller = LockedCycleLabeller(chain, forcing,
                                   **{k: options[k] for k in LABELLER_OPTIONS if k in options})
    return basin_fractions(chain, forcing, settings, ics=ics, labeller=labeller,
                           n_workers=options.get("n_workers", 1),
                           progress=options.get("progress", False))


@dataclass(frozen=True)
class BasinStudy:
    """Per-point basin study: stability code, fractions and standard errors per label.

    ``options`` (keys of :data:`STUDY_OPTIONS`) set the run settings and the labeller's
    tolerances; inside a sweep each point runs single-threaded (the sweep spreads the
    points).
    """

    n_ics: int = 200
    seed: int = 0
    options: dict = field(default_factory=dict)
    #: Fixed result columns (point names must differ); ``f_*``/``se_*`` columns too.
    columns = ("code", "n_ics", "modes_reached")
    column_prefixes = ("f_", "se_")

    def __post_init__(self):
        object.__setattr__(self, "n_ics", as_int(self.n_ics, "n_ics", minimum=1))
        object.__setattr__(self, "seed", as_seed(self.seed))
        check_study_options(self.options)

    def __call__(self, ch, forcing) -> dict:
        """The point's store row (:func:`basin_row`) from a basin study of ``ch``."""
        bf = study_basins(ch, forcing, self.options, n_ics=self.n_ics, seed=self.seed)
        return basin_row(ch, forcing, bf)


def basin_row(chain, forcing, bf) -> dict:
    """Store columns of one basin study: code, n_ics, modes reached, ``f_*``/``se_*`` per label."""
    row = {"code": stability_code(chain, forcing), "n_ics": bf.n_ics,
           "modes_reached": ",".join(str(k) for k in bf.modes_reached)}
    for label in sorted(bf.counts):
        name = {MIXED: "mixed", -1: "diverged", 0: "other"}.get(label, f"mode{label}")
        row[f"f_{name}"] = bf.fractions[label]
        row[f"se_{name}"] = bf.stderr[label]
    return row


@dataclass(frozen=True)
class CodeStudy:
    """Cheap per-point study: the predicted stability code and the modal data."""

    columns = ("code",)
    column_prefixes = ("omega",)

    def __call__(self, ch, forcing) -> dict:
        row = {"code": stability_code(ch, forcing)}
        row.update({f"omega{i + 1}": float(w) for i, w in enumerate(ch.omega)})
        return row


def _evaluate(point, build, study) -> dict:
    """One point: ``study(*build(point))``; an unreachable point (ValueError, e.g. a
    DesignError) becomes a row with its message, so it is not retried forever."""
    try:
        built = build(point)
    except ValueError as exc:
        return {"error": " ".join(str(exc).split()) or type(exc).__name__}
    if not (isinstance(built, tuple) and len(built) == 2):
        raise ArgumentTypeError(f"`build` must return (chain, forcing), got "
                                f"{type(built).__name__} at point {tuple(point)}")
    ch, forcing = built
    row = study(ch, forcing)
    if not isinstance(row, Mapping):
        raise ArgumentTypeError(f"`study` must return a dict of scalars, got "
                                f"{type(row).__name__} at point {tuple(point)}")
    row = dict(row)
    row["error"] = ""
    return row


# -- store ------------------------------------------------------------------------------
def describe(obj) -> dict:
    """The settings that identify a builder or study in a store's record.

    A dataclass (as :class:`ChainFromQ`, :class:`BasinStudy`) is described by its class and
    every field; an object with a ``sweep_identity()`` method by what that returns;
    any other callable by its qualified name only -- its parameters are then not checked.
    """
    cls = obj if callable(obj) and isinstance(obj, type) else type(obj)
    if inspect.isfunction(obj) or inspect.ismethod(obj) or inspect.isbuiltin(obj):
        return {"type": f"{obj.__module__}.{obj.__qualname__}"}
    desc = {"type": f"{cls.__module__}.{cls.__qualname__}"}
    if dataclasses.is_dataclass(obj):
        desc.update({f.name: jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)})
    elif hasattr(obj, "sweep_identity"):
        desc.update(jsonable(obj.sweep_identity()))
    return desc


def saf_version() -> str:
    """The installed saf_core version (``unknown`` when it is not installed)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("saf_core")
    except PackageNotFoundError:  # pragma: no cover - not installed
        return "unknown"


def sweep_identity(build, study, names) -> dict:
    """What a sweep store records about the computation that filled it."""
    return jsonable({"build": describe(build), "study": describe(study),
                     "names": list(names), "saf_core": saf_version()})


#: Largest worker count accepted (processes are real; more than this is a typo).
MAX_WORKERS = 1024
#: Largest number of points one sweep accepts (a guard against a mistyped axis).
MAX_POINTS = 1_000_000


def _as_points(points):
    if isinstance(points, (str, bytes, Mapping)) or not hasattr(points, "__iter__"):
        raise ArgumentTypeError(f"`points` must be a sequence of points (numbers or tuples "
                                f"of numbers), got {type(points).__name__}")
    out = []
    for p in points:
        if len(out) >= MAX_POINTS:
            raise ValueError(f"`points` has more than {MAX_POINTS} points")
        arr = np.atleast_1d(_point_array(p))
        tup = tuple(arr.tolist())
        if arr.ndim != 1 or not tup or not all(math.isfinite(v) for v in tup):
            raise ValueError(f"`points` must hold finite numbers, got {p!r}")
        out.append(tup)
    if not out:
        raise ValueError("`points` is empty")
    if len({len(p) for p in out}) != 1:
        raise ValueError("`points` must all have the same number of coordinates")
    return out


def _point_array(p):
    if isinstance(p, (str, bytes)):
        raise ArgumentTypeError(f"`points` must hold numbers, got {p!r}")
    raw = np.asarray(p)
    if raw.dtype.kind not in "iuf":
        raise ArgumentTypeError(f"`points` must hold real numbers, got {p!r}")
    return raw.astype(float)


def _check_names(names, k, study):
    names = tuple(names)
    if not all(isinstance(n, str) and n for n in names):
        raise ArgumentTypeError(f"`names` must be non-empty strings, got {names!r}")
    if len(names) != k or len(set(names)) != k:
        raise ValueError(f"`names` must be {k} distinct column names, got {names}")
    fixed = set(RESERVED_COLUMNS) | set(getattr(study, "columns", ()))
    prefixes = tuple(getattr(study, "column_prefixes", ()))
    clash = [n for n in names if n in fixed or (prefixes and n.startswith(prefixes))]
    if clash:
        raise ValueError(f"`names` {clash} collide with result columns of the study "
                         f"({sorted(fixed)}, {list(prefixes)}*)")
    return names


def sweep(points, build, study=None, *, names=None, executor: Executor | None = None,
          n_workers: int | None = None, store="results.parquet", overwrite: bool = False,
          progress: bool = True):
    """Run ``study(*build(point))`` for every point; one row per point in ``store``.

    Parameters
    ----------
    points : iterable of float or sequence of float
        The grid, e.g. ``[(q1, q2), ...]``.  A builder with a ``check_point`` method
        (:class:`ChainFromQ`, :class:`ChainFromQTilde`) checks every point before any work.
    build : callable
        ``point -> (chain, forcing)``, e.g. :class:`ChainFromQ` or :class:`ChainFromQTilde`.
        A ``ValueError`` (such as an unreachable design) is recorded in the row's
        ``error`` column; such a row is not a result and is computed again on resume.
    study : callable, optional
        ``(chain, forcing) -> dict`` of scalars; default :class:`BasinStudy`.
    names : sequence of str, optional
        Column names of the point coordinates (default from ``build.names`` or
        ``p1, p2, ..``); they may not collide with result columns.
    executor : concurrent.futures.Executor or dask.distributed.Client, optional
        Default: a local :class:`~concurrent.futures.ProcessPoolExecutor` with
        ``n_workers`` (default ``os.cpu_count()``) processes.  Results do not depend on
        the executor (nor on BLAS thread settings).  A dask client's workers must run the
        same saf_core (checked when the sweep starts); see ``saf_core.connect_scheduler``.
    store : str or path or None
        ``.parquet``/``.pq`` or ``.csv`` file in an existing, writable folder; see
        :mod:`saf_core.studies.store` for the format.  It records the settings (builder and
        study with their parameters, names, saf_core version); a store made with
        other settings is refused, naming what differs.  Points already in it are not
        recomputed; it is rewritten atomically after each finished point and locked
        while the sweep runs.  None: keep nothing.
    overwrite : bool
        Discard an existing ``store`` (of any settings) and start afresh.
    progress : bool
        tqdm progress bar over points.

    Returns
    -------
    pandas.DataFrame
        All rows (previously stored and new), in the order of ``points``.

    Notes
    -----
    Ctrl-C (``KeyboardInterrupt``) or SIGTERM stops the sweep and the workers of its
    own process pool at once (on a dask cluster: cancels the sweep's tasks there);
    finished points are in the store, and the sweep resumes where it stopped when run
    again.  A dask worker that dies mid-task loses nothing (its points run on another
    worker); a lost scheduler stops the sweep with ``SchedulerLost``.

    Examples
    --------
    >>> from concurrent.futures import ThreadPoolExecutor
    >>> from saf_core.studies.sweeps import sweep, ChainFromQ, CodeStudy
    >>> with ThreadPoolExecutor(1) as pool:
    ...     df = sweep([(0.3,), (1.0,), (3.0,)], ChainFromQ(), CodeStudy(), executor=pool,
    ...                store=None, progress=False)
    >>> df["code"].tolist()
    ['SU', 'SS', 'US']
    """
    pts = _as_points(points)
    if not callable(build):
        raise ArgumentTypeError("`build` must be callable: point -> (chain, forcing)")
    study = BasinStudy() if study is None else study
    if not callable(study):
        raise ArgumentTypeError("`study` must be callable: (chain, forcing) -> dict")
    k = len(pts[0])
    if names is None:
        names = build.names(k) if hasattr(build, "names") else tuple(f"p{i + 1}" for i in range(k))
    names = _check_names(names, k, study)
    if n_workers is not None:
        n_workers = as_int(n_workers, "n_workers", minimum=1, maximum=MAX_WORKERS)
    overwrite = as_bool(overwrite, "overwrite")
    progress = as_bool(progress, "progress")
    if executor is not None and not (hasattr(executor, "submit")
                                     or hasattr(executor, "get_executor")):
        raise ArgumentTypeError("`executor` must be a concurrent.futures.Executor or a dask Client")
    if executor is None or isinstance(executor, ProcessPoolExecutor):   # (dask cloudpickles)
        _check_picklable(build, "build")
        _check_picklable(study, "study")
    if hasattr(build, "check_point"):
        for p in pts:
            build.check_point(p)
    path = store_path(store)
    identity = sweep_identity(build, study, names)
    if path is None:
        return _run(pts, build, study, names, executor, n_workers, None, identity, {}, progress)
    with StoreLock(path):
        remove_stale_temporaries(path)
        rows = {} if overwrite else _stored_rows(path, identity, names)
        return _run(pts, build, study, names, executor, n_workers, path, identity, rows,
                    progress)


def _check_picklable(obj, name: str) -> None:
    """A process pool sends ``obj`` to its workers: it must pickle."""
    import pickle

    try:
        pickle.dumps(obj)
    except (pickle.PicklingError, AttributeError, TypeError) as exc:
        raise ArgumentTypeError(f"`{name}` must be picklable to run on a process pool ({exc}); "
                                "use a module-level function or dataclass, or "
                                "executor=ThreadPoolExecutor(...)") from None


def _stored_rows(path, identity, names):
    """Finished rows of an existing store made with the same settings, by point."""
    done, stored = read_store_with_identity(path)
    if stored is None and done.empty and not path.exists():
        return {}
    if stored is None:
        raise StoreError(f"`store` {str(path)!r} has no saf_core settings record (another "
                         "program or an older saf_core wrote it); use overwrite=True "
                         "(CLI: --overwrite) to replace it")
    differences = identity_differences(stored, identity)
    if differences:
        shown = "; ".join(differences[:3]) + ("; ..." if len(differences) > 3 else "")
        raise StoreError(f"`store` {str(path)!r} was made with other settings ({shown}); "
                         "use another store, or overwrite=True (CLI: --overwrite) to "
                         "start afresh")
    missing = [n for n in names if n not in done.columns]
    if missing:
        raise StoreError(f"`store` {str(path)!r} has no columns {missing}")
    rows = {}
    for rec in done.to_dict("records"):
        point = tuple(float(rec[n]) for n in names)
        rows[point] = rec
    return rows


def _run_local(todo, build, study, executor, n_workers, record):
    futures = {}
    with executor_for(executor, ProcessPoolExecutor, n_workers or os.cpu_count() or 1) as pool:
        try:
            futures = {pool.submit(_evaluate, p, build, study): p for p in todo}
            for fut in as_completed(futures):
                record({futures[fut]: fut.result()})
        finally:
            for fut in futures:
                fut.cancel()


def _run(pts, build, study, names, executor, n_workers, path, identity, rows, progress):
    import pandas as pd
    from tqdm.auto import tqdm

    def is_result(p):
        return p in rows and not rows[p].get("error", "")

    todo = [p for p in dict.fromkeys(pts) if not is_result(p)]

    def frame():
        ordered = [rows[p] for p in dict.fromkeys(pts + list(rows)) if p in rows]
        return pd.DataFrame(ordered)

    if not todo:
        return frame().reset_index(drop=True)
    with tqdm(total=len(pts), initial=len(pts) - len(todo), unit="point",
              disable=not progress, desc="sweep") as bar:
        def record(finished):
            """Rows of finished points into ``rows`` and the store (one atomic write)."""
            for p, row in finished.items():
                clash = [n for n in names if n in row]
                if clash:
                    raise ValueError(f"`names` {clash} collide with columns the study returns")
                rows[p] = {**dict(zip(names, p)), **row}
            if path is not None:
                try:
                    write_store(frame(), path, identity)
                except OSError as exc:
                    raise OSError(exc.errno, f"`store` {str(path)!r} could not "
                                  f"be written ({exc.strerror})") from None
            bar.update(len(finished))

        if is_dask_client(executor):
            run_on_cluster(executor, todo, partial(_evaluate, build=build, study=study),
                           getattr(study, "n_ics", None), record)
        else:
            _run_local(todo, build, study, executor, n_workers, record)
    return frame().reset_index(drop=True)
