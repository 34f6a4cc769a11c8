"""Phase averages of the discontinuous tip force over independent modal phases.

The averaged equations (eq. 2 for sign forcing, eq. 12 for Heaviside forcing) need
n-dimensional averages over the modal phases.  Every such average is an expectation
over independent arcsine variables ``s_j = cos(phi_j)``, ``phi_j`` uniform on
``[0, pi]``.  We integrate the phase of the *largest* modal contribution in closed
form, which leaves a continuous integrand whose only non-smooth points (square-root
kinks) are known exactly.  The remaining phases are integrated by nested
Gauss-Legendre rules, split at every kink and with a cosine change of variable
that clusters nodes at the piece ends, so that square-root endpoint behaviour
becomes analytic and the rule converges spectrally.  Modes with zero amplitude
enter only through exact moments of ``cos`` and ``sin``.

Everything here works on non-negative contributions; signs are restored by the
callers in :mod:`saf_core.slowflow`.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import special

#: Gauss-Legendre nodes per piece of each phase integral.  Chosen by a convergence
#: study: worst case (a dominant contribution equal to the sum of the others, where
#: the level functions have x*log(x) kinks) 5e-9; generic cases 1e-12 or better.
NODES_PER_PIECE = 28
#: A kink within this relative distance beyond the reach of a phase integral gets
#: NEAR_MISS_LEVELS extra pieces, graded by NEAR_MISS_GRADING towards the near end.
NEAR_MISS_RANGE = 0.5
NEAR_MISS_LEVELS = 8
NEAR_MISS_GRADING = 4.0


def cluster(v):
    """Map [0, 1] onto itself as ``t = (1 - cos(pi v))/2`` (``t ~ v**2`` at both ends).

    Square-root behaviour at a piece end becomes analytic in ``v``, so Gauss rules
    and Chebyshev interpolants in ``v`` converge fast.
    """
    return (1 - np.cos(np.pi * v)) / 2


def cluster_derivative(v):
    return np.pi / 2 * np.sin(np.pi * v)


def uncluster(t):
    """Inverse of :func:`cluster`."""
    return np.arccos(np.clip(1 - 2 * t, -1.0, 1.0)) / np.pi


@lru_cache(maxsize=8)
def _piece_rule(nodes: int):
    """Gauss-Legendre rule on [0, 1] after the clustering map."""
    v, w = np.polynomial.legendre.leggauss(nodes)
    v = (v + 1) / 2
    return cluster(v), cluster_derivative(v) * w / 2


def arcsine_moment(cos_power: int, sin_power: int) -> float:
    """``E[cos(phi)**a * sin(phi)**b]`` for ``phi`` uniform on ``[0, pi]``."""
    if cos_power % 2:
        return 0.0
    a, b = cos_power, sin_power
    # (1/pi) * B((a+1)/2, (b+1)/2)
    return float(np.exp(special.betaln((a + 1) / 2, (b + 1) / 2)) / np.pi)


@dataclass(frozen=True)
class Column:
    """One expectation ``E[f(z) * prod_l cos(phi_l)**a_l * sin(phi_l)**b_l]``.

    ``func`` indexes the innermost closed-form functions; ``powers`` maps a mode
    index (position in the caller's mode list) to its ``(a, b)`` exponents.
    """

    func: int
    powers: tuple[tuple[int, int, int], ...] = ()

    def exponents(self, mode: int) -> tuple[int, int]:
        a = b = 0
        for m, pa, pb in self.powers:
            if m == mode:
                a += pa
                b += pb
        return a, b


def nested_expectation(amplitudes, inner, kinks, columns, nodes=NODES_PER_PIECE):
    """Expectations of ``inner(d)`` columns over ``d = sum_j amplitudes[j]*cos(phi_j)``.

    Parameters
    ----------
    amplitudes : sequence of float
        Non-negative contributions of the numerically integrated modes; zero entries
        are integrated exactly by moments.
    inner : callable
        ``inner(d) -> array (len(d), n_funcs)``, continuous in ``d`` and smooth
        except at ``kinks``.
    kinks : sequence of float
        Values of ``d`` where ``inner`` has square-root type singularities.
    columns : sequence of Column
        What to average; ``powers`` refer to indices into ``amplitudes``.

    Returns
    -------
    ndarray, shape (len(columns),)
    """
    amplitudes = np.asarray(amplitudes, dtype=float)
    active = [j for j in range(amplitudes.size) if amplitudes[j] > 0]
    # zero-amplitude modes factor out as exact moments
    factors = np.ones(len(columns))
    for j in range(amplitudes.size):
        if amplitudes[j] > 0:
            continue
        for c, col in enumerate(columns):
            a, b = col.exponents(j)
            if a or b:
                factors[c] *= arcsine_moment(a, b)
    keep = np.nonzero(factors)[0]
    if keep.size == 0:
        return factors
    # integrate small contributions outermost: fewer reachable kinks per level
    order = sorted(active, key=lambda j: amplitudes[j])
    amps = amplitudes[order]
    cols = [columns[c] for c in keep]
    func_index = np.array([col.func for col in cols])
    powers = np.array([[col.exponents(j) for j in order] for col in cols], dtype=float)
    if powers.size == 0:
        powers = powers.reshape(len(cols), 0, 2)
    reach = np.concatenate([[0.0], np.cumsum(amps)])

    def evaluate_inner(d):
        return inner(d)[:, func_index]

    # Build F_j(c) = E[F_{j+1}(c + p_j cos(phi_j)) w_j] from the innermost level out,
    # each as a piecewise interpolant on its range [-reach_j, reach_j]: the cost grows
    # linearly with the number of modes instead of as a power.
    evaluate, level_kinks = evaluate_inner, np.asarray(kinks, dtype=float)
    for j in range(amps.size - 1, 0, -1):
        p, half_range = amps[j], reach[j]
        own_kinks = np.concatenate([level_kinks - p, level_kinks + p])
        own_kinks = np.unique(own_kinks[np.abs(own_kinks) < half_range * (1 + NEAR_MISS_RANGE) + p])
        interpolant = _PiecewiseInterpolant(half_range, own_kinks, nodes + 4)
        values = _phase_integral(evaluate, level_kinks, p, interpolant.nodes, powers[:, j, :], nodes)
        evaluate = interpolant.fitted(values)
        level_kinks = own_kinks
    if amps.size:
        result = _phase_integral(evaluate, level_kinks, amps[0], np.zeros(1), powers[:, 0, :], nodes)[0]
    else:
        result = evaluate(np.zeros(1))[0]
    out = np.zeros(len(columns))
    out[keep] = result * factors[keep]
    return out


def _graded_cuts(distance, scale):
    """Cut positions ``distance * grading**m`` (capped at ``scale``) towards a near-miss."""
    return np.minimum(distance[..., None] * NEAR_MISS_GRADING ** np.arange(NEAR_MISS_LEVELS), scale)


def _phase_integral(evaluate, kinks, p, c, powers, nodes):
    """``E_phi[evaluate(c + p cos(phi)) * cos^a sin^b]`` for every ``c``, split at kinks."""
    t, dt = _piece_rule(nodes)
    rel = (kinks[None, :] - c[:, None]) / p
    cuts = [np.arccos(np.clip(rel, -1.0, 1.0))]
    # A kink just beyond the reach of c + p*cos(phi) makes the integrand nearly
    # singular at phi = 0 (or pi); grade the pieces geometrically towards that end.
    miss = np.abs(rel) - 1
    near = (miss > 0) & (miss < NEAR_MISS_RANGE)
    if np.any(near):
        graded = _graded_cuts(np.sqrt(2 * np.where(near, miss, 0.0)), np.pi)
        graded = np.where(near[..., None], graded, 0.0)
        graded = np.where((rel > 0)[..., None], graded, np.pi - graded)
        cuts.append(graded.reshape(c.size, -1))
    edges = np.sort(np.concatenate([np.zeros((c.size, 1)), *cuts, np.full((c.size, 1), np.pi)], axis=1), axis=1)
    width = np.diff(edges, axis=1)
    row, piece = np.nonzero(width > 1e-15)
    lo, width = edges[row, piece], width[row, piece]
    phi = lo[:, None] + width[:, None] * t
    cos_phi = np.cos(phi)
    values = evaluate((c[row][:, None] + p * cos_phi).ravel())
    values = values.reshape(phi.shape + (values.shape[-1],))
    w = (width[:, None] * dt / np.pi)[..., None] * cos_phi[..., None] ** powers[:, 0]
    if np.any(powers[:, 1]):
        w = w * np.sin(phi)[..., None] ** powers[:, 1]
    piece_sums = np.einsum("qnc,qnc->qc", values, w)
    starts = np.flatnonzero(np.r_[True, row[1:] != row[:-1]])
    out = np.zeros((c.size, values.shape[-1]))
    out[row[starts]] = np.add.reduceat(piece_sums, starts, axis=0)
    return out


class _PiecewiseInterpolant:
    """Barycentric Chebyshev interpolation on ``[-half_range, half_range]``, split at kinks.

    Each piece uses the clustering map ``x = lo + width*cluster(v)`` so that the
    square-root and ``x log x`` behaviour at a piece end is smooth in ``v``.
    """

    def __init__(self, half_range, kinks, nodes):
        inside = kinks[np.abs(kinks) < half_range]
        edges = [np.array([-half_range, half_range]), inside]
        for sign in (1.0, -1.0):  # near-miss kinks beyond either end of the range
            gap = sign * kinks - half_range
            gap = gap[(gap > 0) & (gap < NEAR_MISS_RANGE * half_range)]
            if gap.size:
                cuts = _graded_cuts(gap, 2 * half_range).ravel()
                edges.append(sign * (half_range - cuts))
        edges = np.unique(np.clip(np.concatenate(edges), -half_range, half_range))
        self.edges = edges[np.r_[True, np.diff(edges) > 1e-14 * half_range]]
        self.edges[-1] = half_range
        k = np.arange(nodes)
        self.v = (1 - np.cos(np.pi * k / (nodes - 1))) / 2
        self.weights = (-1.0) ** k
        self.weights[[0, -1]] *= 0.5
        lo, width = self.edges[:-1], np.diff(self.edges)
        self.nodes = (lo[:, None] + width[:, None] * cluster(self.v)).ravel()
        self._shape = (lo.size, nodes)

    def fitted(self, values):
        table = values.reshape(self._shape + (values.shape[-1],))
        edges, v_nodes, weights = self.edges, self.v, self.weights

        def evaluate(x):
            piece = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
            lo, width = edges[piece], edges[piece + 1] - edges[piece]
            v = uncluster((x - lo) / width)
            out = np.empty((x.size, table.shape[-1]))
            for index in np.unique(piece):
                sel = piece == index
                diff = v[sel, None] - v_nodes[None, :]
                diff[diff == 0] = 1e-300
                kernel = weights / diff
                out[sel] = (kernel @ table[index]) / kernel.sum(axis=1, keepdims=True)
            return out

        return evaluate


# ---------------------------------------------------------------------------
# Innermost closed forms: one phase integrated exactly.
# ---------------------------------------------------------------------------

def sign_inner(d, a):
    """Averages over the phase of contribution ``a`` of ``sign(a sin(theta) + d)``.

    Columns: 0 ``E[sign]``, 1 ``E[sign*sin]``.
    """
    z = np.clip(d / a, -1.0, 1.0)
    out = np.empty(z.shape + (2,))
    out[..., 0] = 2 / np.pi * np.arcsin(z)
    out[..., 1] = 2 / np.pi * np.sqrt(1 - z * z)
    return out


def heaviside_inner(d, p, x0):
    """Averages over the phase of contribution ``p`` of ``H(x0 + d + p cos(theta))``.

    Columns: 0 ``E[H]``, 1 ``E[H*sin^2]`` (the latter is ``f_8/(2 pi)`` of eq. 18).
    """
    z = np.clip((x0 + d) / p, -1.0, 1.0)
    acos_neg = np.arccos(-z)
    out = np.empty(z.shape + (2,))
    out[..., 0] = acos_neg / np.pi
    out[..., 1] = (acos_neg + z * np.sqrt(1 - z * z)) / (2 * np.pi)
    return out
