"""Symmetric two-switch cycles of the relay chain in closed form.

With ``z = (x, v)`` the chain of eq. (1) under ``+eps sign(v_n)`` is ``z' = A z + b u``,
``A = [[0, I], [-M^-1 K, -beta M^-1 K]]``, ``b = M^-1 e_n`` on the velocities and
``u = +-eps``.  The relay is odd, so a cycle that switches twice per period can be
symmetric: start on the surface ``v_n = 0`` with ``u = +eps``; after the half period
``h`` the state is ``-z0``, and the second half repeats the first with every sign
flipped.  With ``z_s = -A^-1 b eps`` the static deflection under ``+eps``, the first half
is ``z(t) = z_s + e^{At} (z0 - z_s)``, and ``z(h) = -z0`` gives

    z0(h) = (I + e^{Ah})^-1 (e^{Ah} - I) z_s = V diag(tanh(mu h / 2)) V^-1 z_s,

using ``A = V diag(mu) V^-1`` (the modal diagonalisation of :mod:`saf_core.simulation.switched`).
The half period solves one scalar equation, ``F(h) = v_n(z0(h)) = 0``.  This is
Åström's construction of exact relay oscillations (K. J. Åström, *Oscillations in
systems with relay feedback*, 1995) applied to the chain; ``I + e^{Ah}`` is close to
singular where ``h`` is near an odd multiple of ``pi/omega_j`` -- an odd harmonic of the
cycle resonating with mode ``j`` -- and ``F`` then swings through large values.

Every sign change of ``F`` on a grid fine enough to resolve those swings is refined by
Brent's method; each root is a *candidate*, and it is a cycle only if it is admissible:
the departure from the surface is transversal and ``v_n`` stays positive on the whole
open half period (proven on the exact flow, :func:`saf_core.orbits.events.check_segment`).
A candidate whose ``v_n`` crosses zero inside the half period is not a two-switch cycle;
its crossings are where a cycle with more switches may live (:mod:`.shooting`).

Homogeneity: ``z0`` is linear in ``z_s``, hence in ``eps``, and ``F(h)/eps`` does not
depend on ``eps``: the half periods, and with them the multipliers, depend on the chain
and ``beta`` alone.  First-order averaging expands in ``beta`` (the damping sets the
amplitude ``A* = 4 eps Phi_nk / (pi beta omega_k^3)``), not in ``eps``.
"""
from __future__ import annotations

import cmath

import numpy as np
from scipy import optimize

#: Uniform samples of F across a search window (its smooth part varies slowly).
WINDOW_SAMPLES = 400
#: Samples around each near-singularity of tanh(mu h/2), over +-POLE_SPAN widths.
POLE_SAMPLES = 81
POLE_SPAN = 25.0


def half_period_function(flow):
    """``(F, z0)``: ``F(h) = v_n(z0(h)) / eps`` (vectorised in ``h``) and ``z0(h)``."""
    s = flow.system
    r = 1                                          # u = +eps: region v_n > 0
    c = s.Vinv[r] @ s.Xeq[r]
    a = (s.gvec @ s.V[r]) * c
    mu = s.mu[r]
    scale = float(np.max(np.abs(s.Xeq[r]))) or 1.0

    def F(h):
        h = np.asarray(h, float)
        return (np.tanh(np.multiply.outer(h, mu) / 2) @ a).real / scale

    def z0(h):
        return (s.V[r] @ (np.tanh(mu * h / 2) * c)).real

    return F, z0


_POLE_OFFSETS = np.linspace(-POLE_SPAN, POLE_SPAN, POLE_SAMPLES)


def _grid(flow, lo: float, hi: float) -> np.ndarray:
    """Uniform samples of ``(lo, hi)`` plus dense ones around every near-singularity
    ``h = (2k+1) pi / Im(mu_j)`` of ``tanh(mu_j h / 2)``, over ``POLE_SPAN`` widths
    ``2 |Re mu_j| h / Im mu_j``."""
    mu = flow.system.mu[1]
    mu = mu[mu.imag > 0]
    wd, decay = mu.imag, -mu.real
    k_hi = int(np.ceil((hi * wd.max() / np.pi - 1) / 2))
    k = np.arange(k_hi + 1)
    hp = ((2 * k[None, :] + 1) * np.pi / wd[:, None]).ravel()
    width = np.maximum(2 * np.repeat(decay / wd, k.size) * hp, 1e-12 * hp)
    near = (hp + POLE_SPAN * width > lo) & (hp - POLE_SPAN * width < hi)
    pts = (hp[near, None] + width[near, None] * _POLE_OFFSETS[None, :]).ravel()
    pts = pts[(pts > lo) & (pts < hi)]
    return np.unique(np.concatenate([np.linspace(lo, hi, WINDOW_SAMPLES + 1), pts]))


def half_period_brackets(flow, lo: float, hi: float) -> list:
    """Intervals ``(a, b)`` inside ``(lo, hi)`` where ``F`` changes sign, each holding
    one root on the sampling grid (refine with :func:`refine_half_period`)."""
    F, _ = half_period_function(flow)
    h = _grid(flow, lo, hi)
    v = F(h)
    out = [(float(h[i]), float(h[i + 1]))
           for i in np.flatnonzero(np.sign(v[:-1]) * np.sign(v[1:]) < 0)]
    return out + [(float(x), float(x)) for x in h[v == 0.0]]


def refine_half_period(flow, a: float, b: float) -> float:
    """The root of ``F`` in ``[a, b]`` by Brent's method on a scalar closed form."""
    if a == b:
        return a
    s = flow.system
    c = s.Vinv[1] @ s.Xeq[1]
    coef = [complex(v) for v in (s.gvec @ s.V[1]) * c]
    half_mu = [complex(m) / 2 for m in s.mu[1]]
    terms = list(zip(coef, half_mu))

    def F(h):
        return sum(a_j * cmath.tanh(m_j * h) for a_j, m_j in terms).real

    return optimize.brentq(F, a, b, xtol=1e-15 * a, rtol=1e-15, maxiter=200)


def half_period_roots(flow, lo: float, hi: float) -> np.ndarray:
    """Every half period ``h`` in ``(lo, hi)`` where ``F`` changes sign (refined)."""
    return np.array(sorted(refine_half_period(flow, a, b)
                           for a, b in half_period_brackets(flow, lo, hi)))


def symmetric_candidate(flow, h: float):
    """The two-switch candidate of half period ``h``: switch states, durations, regions."""
    _, z0 = half_period_function(flow)
    start = z0(h)
    start[flow.surface_index] = 0.0
    return [start, -start], [h, h], [1, 0]
