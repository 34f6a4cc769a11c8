"""Non-smooth events of a candidate orbit: admissibility, grazing, extra crossings.

A chain of segments is an orbit of the switched system only if every segment stays on
its own side of the switching surface between its two switches.  On a segment of
region ``r`` (side ``s = +1`` for ``g > 0``, ``-1`` for ``g < 0``) the switching function
is the closed form ``g(t) = geq + Re(sum_j c_j e^{mu_j t})`` (:mod:`.flow`), with
``g(0) = g(T) = 0``.  We *prove* ``s g(t) > 0`` on ``(0, T)`` rather than look at a
grid alone:

* a bound ``B >= max |g''|`` on ``[0, T]`` is ``sum_j |c_j| |mu_j|^2 max(1, e^{Re mu_j T})``;
* near the ends, ``s g(t) >= d0 t - B t^2/2`` with ``d0 = s g'(0) > 0`` (transversal
  departure), positive for ``t < 2 d0/B`` -- likewise before the arrival;
* in between, on each sample interval of length ``delta`` the linear interpolant of the
  end values minus ``B delta^2/8`` bounds ``s g`` from below; intervals where this
  bound is not positive are bisected until it is, or a sample with ``s g <= 0`` shows a
  crossing the candidate ignores.

The *grazing margin* of an orbit is the smallest of, over all its segments, the
transversality ``|g'|`` at the switches and the interior clearance ``min s g`` at the
local minima, each divided by the largest ``|g'|`` resp. ``|g|`` along the orbit: it is
dimensionless and tends to 0 at a grazing bifurcation -- for the relay, the tip
acceleration at a switch tends to 0 or the tip velocity touches 0 inside a segment; for
the Heaviside forcing, ``|v_n|`` at a crossing tends to 0 or an extreme of ``x_n``
reaches ``-x0`` (di Bernardo et al., *Piecewise-smooth Dynamical Systems*, 2008, on
grazing of piecewise-smooth flows).  Passing through such a point the number of switches per period changes; the
code flags it instead of stepping across.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Bisection rounds before an interval that cannot be certified counts as grazing.
MAX_BISECTIONS = 40
#: Samples per period of the fastest eigenvalue for the first pass.
SAMPLES_PER_PERIOD = 8


@dataclass(frozen=True)
class SegmentCheck:
    """Result of :func:`check_segment`.

    ``admissible``: ``s g > 0`` proven on ``(0, T)`` with transversal ends;
    ``crossings``: times inside ``(0, T)`` where ``s g`` was found ``<= 0`` (one sample
    per sign change, refined), empty when admissible; ``departure``, ``arrival``:
    ``s g'(0)`` and ``-s g'(T)`` (both positive for a transversal segment);
    ``clearance``: smallest ``s g`` at an interior local minimum (``inf`` if none);
    ``g_max``, ``dg_max``: largest ``|g|`` and ``|g'|`` seen (scales of the margin).
    """

    admissible: bool
    crossings: tuple
    departure: float
    arrival: float
    clearance: float
    g_max: float
    dg_max: float
    undecided: bool = False


def _g(c, mu, geq, t, k=0):
    e = np.exp(np.multiply.outer(np.asarray(t, float), mu)) * (c * mu**k)
    return e.sum(axis=-1).real + (geq if k == 0 else 0.0)


def check_segment(c, mu, geq, T: float, side: int) -> SegmentCheck:
    """Certify ``side * g(t) > 0`` on ``(0, T)`` for ``g = geq + Re(sum c e^{mu t})``."""
    s = float(side)
    d0 = s * float(_g(c, mu, geq, 0.0, 1))
    dT = -s * float(_g(c, mu, geq, T, 1))
    growth = np.maximum(1.0, np.exp(mu.real * T))
    B = float(np.sum(np.abs(c) * np.abs(mu) ** 2 * growth)) + 1e-300
    fastest = float(np.max(np.abs(mu)))
    m = int(min(max(16, SAMPLES_PER_PERIOD * T * fastest / (2 * np.pi) + 16), 200_000))
    t = np.linspace(0.0, T, m + 1)
    G = s * _g(c, mu, geq, t)
    dG = s * _g(c, mu, geq, t, 1)
    g_max = float(np.max(np.abs(G)))
    dg_max = float(np.max(np.abs(dG)))
    # interior local minima of s*g, refined by Newton on g' = 0
    clearance = np.inf
    inner = np.flatnonzero((dG[:-1] < 0) & (dG[1:] >= 0))
    for i in inner:
        lo, hi = t[i], t[i + 1]
        x = 0.5 * (lo + hi)
        for _ in range(30):
            d1 = s * float(_g(c, mu, geq, x, 1))
            d2 = s * float(_g(c, mu, geq, x, 2))
            if d1 < 0:
                lo = x
            else:
                hi = x
            xn = x - d1 / d2 if d2 > 0 else 0.5 * (lo + hi)
            if not lo <= xn <= hi:
                xn = 0.5 * (lo + hi)
            if abs(xn - x) <= 1e-15 * T:
                x = xn
                break
            x = xn
        if 0.0 < x < T:
            clearance = min(clearance, s * float(_g(c, mu, geq, x)))
    if d0 <= 0 or dT <= 0:            # not transversal: no crossings to refine from
        return SegmentCheck(False, (), d0, dT, clearance, g_max, dg_max)
    if np.any(G[1:m] <= 0.0):
        return SegmentCheck(False, tuple(_crossing_times(t, G)), d0, dT, clearance, g_max,
                            dg_max)
    # ends: the quadratic bound certifies [0, a] and [T - b, T]
    a, b = d0 / B, dT / B
    if a + b >= T:
        return SegmentCheck(True, (), d0, dT, clearance, g_max, dg_max)
    lo_t = np.concatenate([t[:-1]])
    hi_t = t[1:]
    keep = (hi_t > a) & (lo_t < T - b)
    lo_t, hi_t = np.maximum(lo_t[keep], a), np.minimum(hi_t[keep], T - b)
    for _ in range(MAX_BISECTIONS):
        glo = s * _g(c, mu, geq, lo_t)
        ghi = s * _g(c, mu, geq, hi_t)
        if np.any(glo <= 0) or np.any(ghi <= 0):
            where = np.concatenate([lo_t[glo <= 0], hi_t[ghi <= 0]])
            return SegmentCheck(False, tuple(sorted(set(where.tolist()))), d0, dT, clearance,
                                g_max, dg_max)
        width = hi_t - lo_t
        fail = np.minimum(glo, ghi) - B * width**2 / 8 <= 0
        if not np.any(fail):
            return SegmentCheck(True, (), d0, dT, clearance, g_max, dg_max)
        lo_t, hi_t = lo_t[fail], hi_t[fail]
        mid = 0.5 * (lo_t + hi_t)
        lo_t, hi_t = np.concatenate([lo_t, mid]), np.concatenate([mid, hi_t])
        if lo_t.size > 400_000:
            break
    return SegmentCheck(False, (), d0, dT, clearance, g_max, dg_max, undecided=True)


def _crossing_times(t, G):
    """The sign changes inside ``(0, T)`` (the ends lie on the surface by construction)."""
    neg = G <= 0
    neg[0] = neg[-1] = False
    starts = np.flatnonzero(neg[1:] & ~neg[:-1]) + 1
    ends = np.flatnonzero(~neg[1:] & neg[:-1]) + 1
    out = []
    for i0 in starts:
        out.append(float(t[i0 - 1] + (t[i0] - t[i0 - 1]) * G[i0 - 1] / (G[i0 - 1] - G[i0])))
    for i1 in ends:
        out.append(float(t[i1 - 1] + (t[i1] - t[i1 - 1]) * G[i1 - 1] / (G[i1 - 1] - G[i1])))
    return sorted(out)


def grazing_margin(checks) -> float:
    """Dimensionless distance of an orbit from grazing (see the module docstring)."""
    g_scale = max(ch.g_max for ch in checks) or 1.0
    dg_scale = max(ch.dg_max for ch in checks) or 1.0
    slopes = min(min(ch.departure, ch.arrival) for ch in checks) / dg_scale
    clear = min(ch.clearance for ch in checks) / g_scale
    return float(min(slopes, clear))
