"""The two caches of designs: an in-process LRU and a disk cache keyed by the design's
arguments and the source of the code that computes it."""
from __future__ import annotations

import functools
import inspect
import warnings
from pathlib import Path

import numpy as np
import scipy

from .. import model, resonance
from .._util import disk_cache, validation
from .._util.threads import single_threaded_blas
from ..averaging import axial, bessel_average, phase_average, slowflow
from ..model.chain import AveragingValidityWarning, Chain
from .search import DEFAULT_SCREEN, DesignError


def _sources(folder: Path) -> list[str]:
    return sorted(str(path) for path in folder.glob("*.py"))


# The disk cache of designs is keyed by the code that computes them (and the numerics below
# it): every module of the design, model and resonance folders and the averages they use.
DESIGN_FINGERPRINT = disk_cache.source_fingerprint(
    *_sources(Path(__file__).parent), *_sources(Path(model.__file__).parent),
    *_sources(Path(resonance.__file__).parent), validation.__file__,
    *(module.__file__ for module in (slowflow, phase_average, bessel_average, axial)),
    np.__version__, scipy.__version__)


def _memo_key(targets, options: dict):
    """``(targets, options)`` of the in-process cache: hashable, or ValueError/TypeError."""
    values = np.asarray(targets, dtype=object)
    if values.ndim != 1:
        raise ValueError
    key = (tuple(None if t is None else float(t) for t in values), tuple(sorted(options.items())))
    hash(key)
    return key


def _disk_key(targets, options) -> list:
    return [list(targets), [list(item) for item in options]]


def _entry_problem(value, targets, options) -> str | None:
    """Why a stored design may not be served for ``(targets, options)``, or None: it must
    be an error message, or a chain of the right size and ``beta`` whose own ``q`` (or
    ``q~``), recomputed from its masses and stiffnesses, meets the targets as a design
    does (:data:`~saf_core.design.targets.TARGET_RTOL`, free ``q~`` entries at most
    ``free_max``)."""
    from .targets import DEFAULT_FREE_MAX, TARGET_RTOL

    if not isinstance(value, dict):
        return f"the record holds {type(value).__name__}, not a design"
    if "error" in value:
        return None if set(value) == {"error"} and isinstance(value["error"], str) \
            else "a malformed error record"
    expected = {"masses", "stiffnesses", "beta", "warnings"}
    if set(value) != expected:
        return f"its keys are {sorted(value)}, not {sorted(expected)}"
    opts = dict(options)
    kind = "q_tilde" if "eps" in opts else "q"
    n = len(targets) + 1 if kind == "q" else len(targets)
    try:
        masses = validation.as_positive_vector(value["masses"], "masses", length=n)
        stiffnesses = validation.as_positive_vector(value["stiffnesses"], "stiffnesses", length=n)
        beta = validation.as_positive_scalar(value["beta"], "beta")
    except ValueError as exc:
        return str(exc)
    if beta != opts["beta"]:
        return f"its `beta` is {beta!r}, the design's {opts['beta']!r}"
    if not (isinstance(value["warnings"], list) and all(isinstance(w, str) for w in value["warnings"])):
        return "its warnings are not a list of messages"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            chain = Chain(masses, stiffnesses, beta)
    except ValueError as exc:
        return f"its chain is invalid ({exc})"
    achieved = chain.q if kind == "q" else chain.q_tilde(opts["eps"])
    wanted = np.array([np.nan if t is None else t for t in targets], dtype=float)
    given = ~np.isnan(wanted)
    if not np.all(np.abs(achieved[given] / wanted[given] - 1) <= TARGET_RTOL) or (
            kind == "q_tilde" and np.any(achieved[~given] > opts.get("free_max", DEFAULT_FREE_MAX))):
        return (f"its chain's own {kind} = {achieved.tolist()} (from its masses and stiffnesses) "
                f"misses the targets {list(targets)}")
    return None


def memoized(design):
    """Cache designs by their (hashable) arguments; each call still returns a new Chain.

    A design costs a fraction of a second to a second of CPU (2-4 masses; the
    benchmarks' ``design_for_q`` row) and notebooks and sweep workers ask for the same
    parameter points again and again.  Two layers hold only the numbers (so callers cannot
    alias each other's chains), failures included: an in-process LRU (``cache_clear()``
    empties it) and a disk cache (:mod:`saf_core._util.disk_cache`) keyed by the arguments
    and this module's source, whose entries are verified when read (:func:`_entry_problem`).
    A design runs on one BLAS thread (:func:`saf_core._util.threads.single_threaded_blas`),
    so that its result does not depend on the thread settings of whoever computed it first.
    """
    disk = disk_cache.DiskCache(f"designs/{design.__name__}", DESIGN_FINGERPRINT)

    @functools.lru_cache(maxsize=256)
    def cached(targets, options):
        key = _disk_key(targets, options)
        stored = disk.get(key, check=lambda value: _entry_problem(value, targets, options))
        if stored is None:
            try:
                # a design's warnings (a chain left inside a locking width) are part of its
                # result: kept with it and issued again on every call
                with warnings.catch_warnings(record=True) as caught, single_threaded_blas():
                    warnings.simplefilter("always", AveragingValidityWarning)
                    chain = design(list(targets), **dict(options))
                stored = {"masses": chain.masses.tolist(),
                          "stiffnesses": chain.stiffnesses.tolist(), "beta": chain.beta,
                          "warnings": list(dict.fromkeys(
                              str(w.message) for w in caught
                              if issubclass(w.category, AveragingValidityWarning)))}
                for w in caught:
                    if not issubclass(w.category, AveragingValidityWarning):
                        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
            except DesignError as exc:
                stored = {"error": str(exc)}
            disk.put(key, stored)
        if "error" in stored:
            return stored["error"]
        return (np.array(stored["masses"]), np.array(stored["stiffnesses"]),
                float(stored["beta"]), tuple(stored.get("warnings", ())))

    target_name = next(iter(inspect.signature(design).parameters))

    @functools.wraps(design)
    def wrapper(*args, **options):
        if len(args) == 1 and target_name not in options:
            targets = args[0]
        elif not args and target_name in options:
            targets = options.pop(target_name)
        else:
            return design(*args, **options)  # let Python report the bad call
        options.setdefault("screen", DEFAULT_SCREEN)   # the default and its name: one entry
        try:
            key = _memo_key(targets, options)
        except (TypeError, ValueError):
            return design(targets, **options)  # let the design report the bad argument
        found = cached(*key)
        if isinstance(found, str):
            raise DesignError(found)
        masses, stiffnesses, beta, issued = found
        for message in issued:
            warnings.warn(message, AveragingValidityWarning, stacklevel=2)
        kind = "q" if "eps" not in options else "q_tilde"
        return Chain(masses, stiffnesses, beta)._designed_for(kind, key[0], options.get("eps"))

    wrapper.cache_clear = cached.cache_clear
    wrapper.disk_cache = disk
    return wrapper


def entry_path(design, targets, **options) -> Path | None:
    """The disk-cache file of the call ``design(targets, **options)`` (None when disabled)."""
    options.setdefault("screen", DEFAULT_SCREEN)
    return design.disk_cache.path(_disk_key(*_memo_key(targets, options)))


