"""Argument checks shared by every public constructor and function (one place).

Every check raises :class:`ValueError` (wrong value) or :class:`ArgumentTypeError`
(wrong kind of object: a :class:`TypeError` that is also a ``ValueError``) whose
message starts with the argument's own name in backticks, so that callers, the CLI
and tests can match on it.  Checks never let a non-finite
number, a complex number, a bool standing in for a number or a truncated float
through silently.

Threshold convention
--------------------
The paper's stability conditions are strict inequalities (``q_kj < 2``,
``0.5 < q_ij < 2``, ``1 < q~ < 2``).  A ratio within :data:`THRESHOLD_ULPS` units in
the last place of one of these thresholds is counted as *on* it
(:func:`snap_to_thresholds`), and a value on a threshold satisfies none of the strict
inequalities: the mode there is marginal -- its cycle is reported ``U`` (not
asymptotically stable), the mixed-mode saddle does not exist.  Without this, the
same nominal point decided differently depending on the path (``1/0.5`` is exactly
2, a designed chain's ``q`` is 0.5 to 1e-13) and on the BLAS thread count.
"""
from __future__ import annotations

import math
import numbers

import numpy as np

#: Distance (in ulps of the threshold) within which a ratio counts as on the threshold.
THRESHOLD_ULPS = 8


class ArgumentTypeError(TypeError, ValueError):
    """A wrong kind of argument.  A :class:`TypeError`, and a :class:`ValueError` too so
    that ``except ValueError`` (the CLI, older callers) still sees every bad argument."""


def _short(value, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _as_float_array(value, name, what="a sequence of numbers"):
    if isinstance(value, (str, bytes)) or value is None:
        raise ArgumentTypeError(f"`{name}` must be {what}, got {_short(value)}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):     # ragged nesting
        raise ValueError(f"`{name}` must be {what}, got {_short(value)}") from None
    if raw.dtype.kind == "c":
        raise ArgumentTypeError(f"`{name}` must be real, got complex values {_short(value)}")
    if raw.dtype.kind == "b":
        raise ArgumentTypeError(f"`{name}` must hold numbers, not booleans")
    try:
        return np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentTypeError(f"`{name}` must be {what}, got {_short(value)}") from None


def as_positive_vector(value, name: str, *, length: int | None = None) -> np.ndarray:
    """Return ``value`` as a 1-D float array of positive, finite entries."""
    arr = _as_float_array(value, name)
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"`{name}` must be a non-empty 1-D sequence, got shape {arr.shape}")
    if length is not None and arr.size != length:
        raise ValueError(f"`{name}` must have {length} entries, got {arr.size}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"`{name}` must be positive and finite, got {arr.tolist()}")
    return arr


def as_finite_array(value, name: str, *, shape: tuple | None = None) -> np.ndarray:
    """Return ``value`` as a finite float array (of ``shape`` if given)."""
    arr = _as_float_array(value, name, "an array of numbers")
    if shape is not None and arr.shape != shape:
        raise ValueError(f"`{name}` must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"`{name}` must be finite")
    return arr


def as_scalar(value, name: str) -> float:
    """Return ``value`` as a real float (bool, complex, strings and None refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.ndarray)):
        if isinstance(value, numbers.Complex) and not isinstance(value, numbers.Real):
            raise ArgumentTypeError(f"`{name}` must be real, got {value!r}")
        raise ArgumentTypeError(f"`{name}` must be a number, got {_short(value)}")
    try:
        x = float(value)
    except (TypeError, ValueError):      # an ndarray of size != 1
        raise ArgumentTypeError(f"`{name}` must be a number, got {_short(value)}") from None
    return x


def as_positive_scalar(value, name: str) -> float:
    """Return ``value`` as a positive, finite float."""
    x = as_scalar(value, name)
    if not math.isfinite(x) or x <= 0:
        raise ValueError(f"`{name}` must be positive and finite, got {value!r}")
    return x


def as_finite_scalar(value, name: str) -> float:
    """Return ``value`` as a finite float."""
    x = as_scalar(value, name)
    if not math.isfinite(x):
        raise ValueError(f"`{name}` must be finite, got {value!r}")
    return x


def as_scalar_in(value, name: str, lo: float, hi: float, *, closed: str = "neither") -> float:
    """Return ``value`` as a float in the interval ``(lo, hi)``; ``closed`` in
    ``{"neither", "left", "right", "both"}`` includes the ends."""
    x = as_finite_scalar(value, name)
    left = x >= lo if closed in ("left", "both") else x > lo
    right = x <= hi if closed in ("right", "both") else x < hi
    if not (left and right):
        bra = "[" if closed in ("left", "both") else "("
        ket = "]" if closed in ("right", "both") else ")"
        raise ValueError(f"`{name}` must lie in {bra}{lo:g}, {hi:g}{ket}, got {value!r}")
    return x


def as_int(value, name: str, *, minimum: int | None = None, maximum: int | None = None) -> int:
    """Return ``value`` as a Python int in ``[minimum, maximum]``; floats (even ``2.0``),
    bools and strings are refused rather than truncated."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ArgumentTypeError(f"`{name}` must be an integer, got {_short(value)}")
    v = int(value)
    if minimum is not None and v < minimum:
        what = {0: "a non-negative integer", 1: "a positive integer"}.get(
            minimum, f"an integer >= {minimum}")
        raise ValueError(f"`{name}` must be {what}, got {value!r}")
    if maximum is not None and v > maximum:
        raise ValueError(f"`{name}` must be an integer <= {maximum}, got {value!r}")
    return v


def as_seed(value, name: str = "seed") -> int:
    """A reproducible random seed: a non-negative integer."""
    return as_int(value, name, minimum=0)


def as_bool(value, name: str) -> bool:
    """Return ``value`` if it is a bool (a string such as ``'no'`` is not)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ArgumentTypeError(f"`{name}` must be True or False, got {_short(value)}")
    return bool(value)


def as_choice(value, name: str, choices) -> str:
    """Return ``value`` if it is one of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"`{name}` must be one of {tuple(choices)}, got {value!r}")
    return value


def as_amplitudes(value, n: int, name: str = "A") -> np.ndarray:
    """Return modal amplitudes as a float array of shape ``(..., n)``, finite."""
    arr = _as_float_array(value, name, "an array of numbers")
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise ValueError(f"`{name}` must have shape (..., {n}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"`{name}` must be finite")
    return arr


def snap_to_thresholds(values, thresholds, ulps: int = THRESHOLD_ULPS) -> np.ndarray:
    """``values`` with every entry within ``ulps`` ulps of one of ``thresholds``
    replaced by that threshold exactly (see the module's threshold convention).

    Examples
    --------
    >>> snap_to_thresholds([0.5 * (1 + 1e-15), 0.6, 2 - 2e-16], (0.5, 1.0, 2.0)).tolist()
    [0.5, 0.6, 2.0]
    """
    out = np.array(values, dtype=float, copy=True)
    for t in thresholds:
        near = np.abs(out - t) <= ulps * np.spacing(float(t))
        out[near] = t
    return out


def as_count(value, name: str, minimum: int = 1, maximum: int | None = None) -> int:
    """``value`` as a count ``>= minimum`` (:func:`as_int`)."""
    return as_int(value, name, minimum=minimum, maximum=maximum)


def as_real_array(value, name: str, *, shape: tuple | None = None) -> np.ndarray:
    """Return ``value`` as a float array (of ``shape`` if given) that may hold NaN (a value
    marked unknown) but no infinity."""
    arr = _as_float_array(value, name, "an array of numbers")
    if shape is not None and arr.shape != shape:
        raise ValueError(f"`{name}` must have shape {shape}, got {arr.shape}")
    if np.any(np.isinf(arr)):
        raise ValueError(f"`{name}` must not be infinite")
    return arr


def as_mode_pair(value, n: int, name: str = "modes") -> tuple:
    """Two distinct 1-based mode numbers in ``1..n``, in the order given."""
    if isinstance(value, (str, bytes)):
        raise ArgumentTypeError(f"`{name}` must be two mode numbers (1-based), got {value!r}")
    try:
        pair = tuple(value)
    except TypeError:
        raise ArgumentTypeError(f"`{name}` must be two mode numbers (1-based), got {value!r}") from None
    if len(pair) != 2:
        raise ValueError(f"`{name}` must be two mode numbers (1-based), got {value!r}")
    i, j = (as_int(m, name) for m in pair)
    if i == j or not (1 <= i <= n and 1 <= j <= n):
        raise ValueError(f"`{name}` must be two distinct modes in 1..{n}, got {value!r}")
    return i, j


def as_time_span(value, name: str = "t_span") -> tuple:
    """``(t0, t1)``, finite, ``t1 > t0``."""
    if isinstance(value, (str, bytes)) or np.ndim(value) != 1 or len(value) != 2:
        raise ValueError(f"`{name}` must be a pair (t0, t1), got {value!r}")
    span = tuple(as_finite_scalar(t, name) for t in value)
    if span[1] <= span[0]:
        raise ValueError(f"`{name}` must be (t0, t1) with finite t1 > t0")
    return span


def as_output_times(value, t_span: tuple, name: str = "t_eval"):
    """None, or a sorted 1-D array of finite times inside ``t_span``."""
    if value is None:
        return None
    times = as_finite_array(value, name)
    if times.ndim != 1 or np.any(np.diff(times) < 0):
        raise ValueError(f"`{name}` must be a sorted 1-D array of times")
    if times.size and (times[0] < t_span[0] or times[-1] > t_span[1]):
        raise ValueError(f"`{name}` must lie inside `t_span` {t_span}")
    return times


def as_mapping(value, name: str, what: str = "options") -> dict:
    """A dict (any mapping) of ``what``; None and other objects refused."""
    from collections.abc import Mapping

    if not isinstance(value, Mapping):
        raise ArgumentTypeError(f"`{name}` must be a dict of {what}, got {_short(value)}")
    return dict(value)
