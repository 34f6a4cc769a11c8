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


def memoized(design):
    """Cache designs by their (hashable) arguments; each call still returns a new Chain.

    A design costs a fraction of a second to a second of CPU (2-4 masses; the
    benchmarks' ``design_for_q`` row) and notebooks and sweep workers ask for the same parameter points again and again.  Two layers hold only the numbers (so callers cannot alias
    each other's chains), failures included: an in-process LRU and a disk cache
    (:mod:`saf_core._util.disk_cache`) keyed by the arguments and this module's source.
    """
    disk = disk_cache.DiskCache(f"designs/{design.__name__}", DESIGN_FINGERPRINT)

    @functools.lru_cache(maxsize=256)
    def cached(targets, options):
        key = [list(targets), [list(item) for item in options]]
        stored = disk.get(key)
        if not (isinstance(stored, dict) and ("error" in stored or "masses" in stored)):
            try:
                # a design's warnings (a chain left inside a locking width) are part of its
                # result: kept with it and issued again on every call
                with warnings.catch_warnings(record=True) as caught:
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
            values = np.asarray(targets, dtype=object)
            if values.ndim != 1:
                raise ValueError
            key = (tuple(None if t is None else float(t) for t in values), tuple(sorted(options.items())))
            hash(key)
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

    return wrapper


