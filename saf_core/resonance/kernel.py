"""Compiled average along the resonant curve of :mod:`saf_core.resonance.flow` (kept apart so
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


@njit(cache=True)
def pair_curve(a_i, a_j, tip_i, tip_j, w_i, w_j, psi, p, r, heaviside, shift):
    """Laurent coefficients, in ``u``, of the switching function of the pair ``(i, j)`` along
    the curve ``theta_i = r u``, ``theta_j = p u + psi/r``, plus ``shift``: the pair's
    ``Phi_n A cos theta`` (Heaviside) or ``b sin theta`` (sign) terms."""
    K = max(p, r)
    coef = np.zeros(2 * K + 1, dtype=np.complex128)
    coef[K] += shift
    for m in range(2):
        freq = r if m == 0 else p
        e = 1.0 + 0.0j if m == 0 else np.exp(1j * (psi / r))
        amp = a_i * tip_i if m == 0 else a_j * tip_j
        if heaviside:
            coef[K + freq] += amp * e / 2
            coef[K - freq] += amp * np.conj(e) / 2
        else:
            amp = amp * (w_i if m == 0 else w_j)
            coef[K + freq] += amp * e / 2j
            coef[K - freq] -= amp * np.conj(e) / 2j
    return coef


@njit(cache=True)
def pair_from_sums(sums, a_i, a_j, tip_i, tip_j, w_i, w_j, psi, r, heaviside):
    """``G_i, G_j, C_i, C_j`` of the pair from the curve's Fourier weights ``sums``.

    Sign forcing: ``sums`` at frequencies ``(r, p, 0)``.  Heaviside forcing: at the
    combinations ``(a, b)`` of ``_HEAVISIDE_COMBOS`` (``a r + b p``), from which the
    averages ``<H sin th_m sin th_k>`` and ``<H sin th_m cos th_k>`` follow with
    ``e_i = e^{i r u}``, ``e_j = e^{i p u} e^{i psi/r}``.
    """
    e_psi = np.exp(1j * psi / r)
    if not heaviside:
        e_i = sums[0]
        e_j = sums[1] * e_psi
        return e_i.imag, e_j.imag, e_i.real, e_j.real
    w00, w20, w02, w11, w1m1 = sums[0], sums[1], sums[2], sums[3], sums[4]
    # M2[m, k] = <H e_m e_k>, M0[m, k] = <H e_m conj(e_k)>
    m2_00, m2_01, m2_11 = w20, w11 * e_psi, w02 * e_psi**2
    m0_00, m0_01, m0_10 = w00, w1m1 * np.conj(e_psi), np.conj(w1m1) * e_psi
    ss00 = -0.5 * m2_00.real + 0.5 * m0_00.real
    ss01 = -0.5 * m2_01.real + 0.5 * m0_01.real
    ss10 = -0.5 * m2_01.real + 0.5 * m0_10.real
    ss11 = -0.5 * m2_11.real + 0.5 * m0_00.real
    sc00 = 0.5 * m2_00.imag + 0.5 * m0_00.imag
    sc01 = 0.5 * m2_01.imag + 0.5 * m0_01.imag
    sc10 = 0.5 * m2_01.imag + 0.5 * m0_10.imag
    sc11 = 0.5 * m2_11.imag + 0.5 * m0_00.imag
    b_i = a_i * tip_i * w_i
    b_j = a_j * tip_j * w_j
    return (b_i * ss00 + b_j * ss10, b_i * ss01 + b_j * ss11,
            b_i * sc00 + b_j * sc10, b_i * sc01 + b_j * sc11)


@njit(cache=True)
def pair_alone(a_i, a_j, tip_i, tip_j, w_i, w_j, psi, p, r, heaviside, base, freqs, tol):
    """``G_i, G_j, C_i, C_j`` of a ``p:r`` pair with every other mode at rest: one
    :func:`curve_fourier` pass along the curve (offset ``base``: ``x0`` or 0)."""
    coef = pair_curve(a_i, a_j, tip_i, tip_j, w_i, w_j, psi, p, r, heaviside, base)
    sums = curve_fourier(coef, heaviside, freqs, tol)
    return pair_from_sums(sums, a_i, a_j, tip_i, tip_j, w_i, w_j, psi, r, heaviside)
