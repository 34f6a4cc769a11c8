"""Compiled average along the resonant curve of :mod:`saf_core.resonant` (kept apart so
that numba's on-disk cache survives edits of the pure-Python module)."""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def curve_fourier(coef, heaviside, freqs, tol):
    """``W(k) = (1/2pi) int w(u) e^{iku} du`` for the interval weights ``w`` of the switching
    function ``T(u) = sum_k coef[k+K] e^{iku}``: ``sign(T)`` (sign forcing) or ``H(T)``.

    The cuts are the unit-circle roots of ``z^K T(z)`` (companion-matrix eigenvalues,
    polished by Newton steps on ``T``); each interval's weight comes from ``T`` at its
    midpoint, so a spurious extra cut only splits an interval.
    """
    K = (coef.size - 1) // 2
    hi = coef.size - 1
    while hi > 0 and abs(coef[hi]) == 0.0:
        hi -= 1
    lo = 0
    while lo < hi and abs(coef[lo]) == 0.0:
        lo += 1
    deg = hi - lo
    cuts = np.empty(deg + 2)
    count = 0
    if deg > 0:
        companion = np.zeros((deg, deg), dtype=np.complex128)
        for m in range(deg):
            companion[0, m] = -coef[hi - 1 - m] / coef[hi]
        for m in range(1, deg):
            companion[m, m - 1] = 1.0
        roots = np.linalg.eigvals(companion)
        scale = 0.0
        for m in range(coef.size):
            scale = max(scale, abs(coef[m]))
        for z in roots:
            if abs(abs(z) - 1.0) >= tol:
                continue
            u = np.angle(z) % (2 * np.pi)
            for _ in range(2):
                value = 0.0
                slope = 0.0
                for m in range(coef.size):
                    e = coef[m] * np.exp(1j * (m - K) * u)
                    value += e.real
                    slope += (1j * (m - K) * e).real
                if abs(slope) > 1e-12 * scale:
                    u -= min(max(value / slope, -1e-3), 1e-3)
            cuts[count] = u % (2 * np.pi)
            count += 1
    edges = np.empty(count + 2)
    edges[0] = 0.0
    edges[1:count + 1] = np.sort(cuts[:count])
    edges[count + 1] = 2 * np.pi
    out = np.zeros(freqs.size, dtype=np.complex128)
    for piece in range(count + 1):
        a = edges[piece]
        b = edges[piece + 1]
        if b - a <= 0.0:
            continue
        mid = 0.5 * (a + b)
        value = 0.0
        for m in range(coef.size):
            value += (coef[m] * np.exp(1j * (m - K) * mid)).real
        w = (1.0 if value > 0 else 0.0) if heaviside else (1.0 if value > 0 else (-1.0 if value < 0 else 0.0))
        if w == 0.0:
            continue
        for n in range(freqs.size):
            k = freqs[n]
            if k == 0:
                out[n] += w * (b - a)
            else:
                out[n] += w * (np.exp(1j * k * b) - np.exp(1j * k * a)) / (1j * k)
    return out / (2 * np.pi)
