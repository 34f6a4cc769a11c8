"""Argument checks shared by the public constructors and functions.

Every check raises :class:`ValueError` whose message starts with the argument's
name in backticks, so that callers (and tests) can match on it.
"""
from __future__ import annotations

import numpy as np


def as_positive_vector(value, name: str, *, length: int | None = None) -> np.ndarray:
    """Return ``value`` as a 1-D float array of positive, finite entries."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a sequence of numbers") from None
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"`{name}` must be a non-empty 1-D sequence, got shape {arr.shape}")
    if length is not None and arr.size != length:
        raise ValueError(f"`{name}` must have {length} entries, got {arr.size}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ValueError(f"`{name}` must be positive and finite, got {arr.tolist()}")
    return arr


def as_positive_scalar(value, name: str) -> float:
    """Return ``value`` as a positive, finite float."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a number, got {value!r}") from None
    if not np.isfinite(x) or x <= 0:
        raise ValueError(f"`{name}` must be positive and finite, got {value!r}")
    return x


def as_finite_scalar(value, name: str) -> float:
    """Return ``value`` as a finite float."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be a number, got {value!r}") from None
    if not np.isfinite(x):
        raise ValueError(f"`{name}` must be finite, got {value!r}")
    return x


def as_amplitudes(value, n: int, name: str = "A") -> np.ndarray:
    """Return modal amplitudes as a float array of shape ``(..., n)``, finite."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"`{name}` must be an array of numbers") from None
    if arr.ndim == 0 or arr.shape[-1] != n:
        raise ValueError(f"`{name}` must have shape (..., {n}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"`{name}` must be finite")
    return arr


def as_count(value, name: str, minimum: int = 1) -> int:
    """``value`` as an int ``>= minimum`` (bools and floats refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"`{name}` must be an integer >= {minimum}, got {value!r}")
    return int(value)
