"""Phase averages of the discontinuous tip force over independent modal phases.

The averaged equations (eq. 2 for sign forcing, eq. 12 for Heaviside forcing) need
n-dimensional averages over the modal phases.  Every such average is an expectation
over independent arcsine variables ``s_j = cos(phi_j)``, ``phi_j`` uniform on
``[0, pi]``.  We integrate the phase of the *largest* modal contribution in closed
form, which leaves a continuous integrand whose only non-smooth points (square-root
kinks) are known exactly.  The remaining phases are integrated level by level:
each level is a Gauss-Legendre rule split at every kink, with a cosine change of
variable that clusters nodes at the piece ends (square-root endpoint behaviour
becomes analytic), and each level's result is kept as a piecewise Chebyshev
interpolant for the next, so the cost grows about linearly with the number of
modes.  Modes with zero amplitude enter only through exact moments of ``cos`` and
``sin``.  The inner loops are compiled with numba (about 1.7x faster than the same
algorithm in vectorised numpy at n = 4; numba is already needed by the simulator).

Everything here works on non-negative contributions; signs are restored by the
callers in :mod:`saf_core.averaging.slowflow`.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numba import njit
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
#: Below this relative miss the near-singular zone is too small to matter (its
#: contribution is ~ miss**1.5): the kink counts as sitting at the end.
NEAR_MISS_FLOOR = 1e-10


def cluster(v):
    """Map [0, 1] onto itself as ``t = (1 - cos(pi v))/2`` (``t ~ v**2`` at both ends).

    Square-root behaviour at a piece end becomes analytic in ``v``, so Gauss rules
    and Chebyshev interpolants in ``v`` converge fast.
    """
    return (1 - np.cos(np.pi * v)) / 2


def cluster_derivative(v):
    """``dt/dv`` of :func:`cluster`."""
    return np.pi / 2 * np.sin(np.pi * v)


@lru_cache(maxsize=8)
def piece_rule(nodes: int):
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
    """One expectation ``E[f(z) * cos(phi_m)**a * sin(phi_m)**b]``.

    ``func`` indexes the innermost closed forms; ``mode`` (a position in the caller's
    list of amplitudes, or None) is the one mode whose phase weights the average.
    """

    func: int
    mode: int | None = None
    cos_power: int = 0
    sin_power: int = 0

    def exponents(self, mode: int) -> tuple[int, int]:
        """``(cos power, sin power)`` of this column for ``mode``: its own powers on its mode,
        ``(0, 0)`` on every other."""
        return (self.cos_power, self.sin_power) if mode == self.mode else (0, 0)


#: Kinds of level function evaluated by the compiled kernel.
SIGN, HEAVISIDE, INTERPOLANT = 0, 1, 2


def nested_expectation(amplitudes, inner, scale, shift, columns, nodes=NODES_PER_PIECE):
    """Expectations of an innermost closed form over ``d = sum_j amplitudes[j]*cos(phi_j)``.

    Parameters
    ----------
    amplitudes : sequence of float
        Non-negative contributions of the numerically integrated modes; zero entries
        are integrated exactly by moments.
    inner : {SIGN, HEAVISIDE}
        The closed form left by the exactly integrated phase, as a function of
        ``z = clip((shift + d)/scale, -1, 1)``: sign forcing ``[2 asin(z)/pi,
        2 sqrt(1-z^2)/pi]`` (averages of ``sign`` and ``sign*sin``); Heaviside forcing
        ``[acos(-z)/pi, (acos(-z) + z sqrt(1-z^2))/(2 pi)]`` (of ``H`` and ``H*sin^2``,
        the latter is ``f_8/(2 pi)`` of eq. 18).  Both have square-root kinks at
        ``d = -shift -+ scale``.
    scale, shift : float
        The exactly integrated contribution (positive) and the offset (``x0``).
    columns : sequence of Column
        What to average; ``func`` picks the closed form, ``mode`` indexes ``amplitudes``.
    nodes : int
        Gauss-Legendre nodes per piece.

    Returns
    -------
    ndarray, shape (len(columns),)
    """
    amplitudes = np.asarray(amplitudes, dtype=float)
    factors = np.ones(len(columns))
    for j in np.flatnonzero(amplitudes <= 0):  # zero-amplitude modes: exact moments
        for c, col in enumerate(columns):
            a, b = col.exponents(j)
            if a or b:
                factors[c] *= arcsine_moment(a, b)
    keep = np.flatnonzero(factors)
    out = np.zeros(len(columns))
    if keep.size == 0:
        return out
    # integrate small contributions outermost: fewer reachable kinks per level
    order = sorted(np.flatnonzero(amplitudes > 0), key=lambda j: amplitudes[j])
    amps = amplitudes[order]
    cols = [columns[c] for c in keep]
    func_index = np.array([col.func for col in cols], dtype=np.int64)
    powers = np.array([[col.exponents(j) for j in order] for col in cols], dtype=np.int64)
    powers = powers.reshape(len(cols), amps.size, 2)
    reach = np.concatenate([[0.0], np.cumsum(amps)])
    t, dt = piece_rule(nodes)

    # F_j(c) = E[F_{j+1}(c + p_j cos(phi_j)) w_j], from the innermost level out, each
    # stored as an interpolant on its range [-reach_j, reach_j].
    level_kinks = np.array([-shift - scale, -shift + scale])
    source = (inner, _EMPTY_TABLE, _EMPTY, _EMPTY, _EMPTY)
    for j in range(amps.size - 1, 0, -1):
        p, half_range = amps[j], reach[j]
        own_kinks = np.concatenate([level_kinks - p, level_kinks + p])
        own_kinks = np.unique(own_kinks[np.abs(own_kinks) < half_range * (1 + NEAR_MISS_RANGE) + p])
        interpolant = _PiecewiseInterpolant(half_range, own_kinks, nodes + 4)
        values = _phase_integral(interpolant.nodes, level_kinks, p, t, dt,
                                 np.ascontiguousarray(powers[:, j, :]), func_index, scale, shift, *source)
        source = (INTERPOLANT, values.reshape(interpolant.shape + (len(cols),)),
                  interpolant.edges, interpolant.v, interpolant.weights)
        level_kinks = own_kinks
    p0 = amps[0] if amps.size else 0.0
    pw0 = np.ascontiguousarray(powers[:, 0, :]) if amps.size else np.zeros((len(cols), 2), np.int64)
    result = _phase_integral(np.zeros(1), level_kinks, p0, t, dt, pw0, func_index, scale, shift, *source)[0]
    out[keep] = result * factors[keep]
    return out


_EMPTY = np.zeros(2)
_EMPTY_TABLE = np.zeros((1, 1, 1))
_ORIGIN = np.zeros(1)
#: Columns of :func:`heaviside_pair`: ``H sin^2`` of the exact phase, then ``H`` weighted
#: by ``sin^2`` of the integrated one.
_PAIR_FUNCS = np.array([1, 0], dtype=np.int64)
_PAIR_POWERS = np.array([[0, 0], [0, 2]], dtype=np.int64)


def heaviside_pair(big, small, shift, nodes=NODES_PER_PIECE):
    """``[E[H sin^2(phi_big)], E[H sin^2(phi_small)]]`` for two positive contributions
    ``big >= small``: the phase of ``big`` in closed form, that of ``small`` by one phase
    integral.

    This is what :func:`nested_expectation` computes for two modes (the same compiled
    call, so the same bits), without its bookkeeping for any number of modes and
    columns: about a tenth of its Python time, for the many evaluations of a root
    search on a plane of two modes.

    Examples
    --------
    >>> cols = [Column(1), Column(0, 0, 0, 2)]
    >>> both = nested_expectation([0.3], HEAVISIDE, 0.5, 0.1, cols)
    >>> bool(np.array_equal(heaviside_pair(0.5, 0.3, 0.1), both))
    True
    """
    t, dt = piece_rule(nodes)
    kinks = np.array([-shift - big, -shift + big])
    return _phase_integral(_ORIGIN, kinks, small, t, dt, _PAIR_POWERS, _PAIR_FUNCS, big, shift,
                           HEAVISIDE, _EMPTY_TABLE, _EMPTY, _EMPTY, _EMPTY)[0]


@njit(cache=True)
def _evaluate(x, out, kind, func_index, scale, shift, table, edges, v_nodes, bary):
    """Write the level function at ``x`` into ``out`` (one value per column)."""
    n_cols = out.size
    if kind == INTERPOLANT:
        piece = np.searchsorted(edges, x, side="right") - 1
        piece = min(max(piece, 0), edges.size - 2)
        lo = edges[piece]
        u = min(max((x - lo) / (edges[piece + 1] - lo), 0.0), 1.0)
        v = np.arccos(1.0 - 2.0 * u) / np.pi
        for col in range(n_cols):
            out[col] = 0.0
        total = 0.0
        for k in range(v_nodes.size):
            diff = v - v_nodes[k]
            if diff == 0.0:
                for col in range(n_cols):
                    out[col] = table[piece, k, col]
                return
            w = bary[k] / diff
            total += w
            for col in range(n_cols):
                out[col] += w * table[piece, k, col]
        for col in range(n_cols):
            out[col] /= total
        return
    z = min(max((shift + x) / scale, -1.0), 1.0)
    root = np.sqrt(max(1.0 - z * z, 0.0))
    for col in range(n_cols):
        f = func_index[col]
        if kind == SIGN:
            out[col] = 2.0 / np.pi * (np.arcsin(z) if f == 0 else root)
        else:
            acos_neg = np.arccos(-z)
            out[col] = acos_neg / np.pi if f == 0 else (acos_neg + z * root) / (2.0 * np.pi)


@njit(cache=True)
def _phase_integral(c, kinks, p, t, dt, powers, func_index, scale, shift,
                    kind, table, edges, v_nodes, bary):
    """``E_phi[F(c + p cos(phi)) cos^a sin^b]`` for every ``c``, split at the kinks of ``F``.

    A kink just beyond the reach of ``c + p cos(phi)`` makes the integrand nearly
    singular at ``phi = 0`` (or ``pi``): the pieces are graded geometrically towards
    that end.  ``p = 0`` just evaluates ``F(c)``.
    """
    n_cols = func_index.size
    out = np.zeros((c.size, n_cols))
    value = np.empty(n_cols)
    if p == 0.0:
        for m in range(c.size):
            _evaluate(c[m], value, kind, func_index, scale, shift, table, edges, v_nodes, bary)
            for col in range(n_cols):
                out[m, col] = value[col]
        return out
    cuts = np.empty(2 + kinks.size * (1 + NEAR_MISS_LEVELS))
    for m in range(c.size):
        cuts[0] = 0.0
        cuts[1] = np.pi
        count = 2
        for k in range(kinks.size):
            rel = (kinks[k] - c[m]) / p
            cuts[count] = np.arccos(min(max(rel, -1.0), 1.0))
            count += 1
            miss = abs(rel) - 1.0
            if NEAR_MISS_FLOOR < miss < NEAR_MISS_RANGE:
                step = np.sqrt(2.0 * miss)
                for _ in range(NEAR_MISS_LEVELS):
                    cut = min(step, np.pi)
                    cuts[count] = cut if rel > 0 else np.pi - cut
                    count += 1
                    step *= NEAR_MISS_GRADING
        edge = np.sort(cuts[:count])
        for piece in range(count - 1):
            lo = edge[piece]
            width = edge[piece + 1] - lo
            if width <= 1e-15:
                continue
            for node in range(t.size):
                phi = lo + width * t[node]
                cos_phi = np.cos(phi)
                sin_phi = np.sin(phi)
                _evaluate(c[m] + p * cos_phi, value, kind, func_index, scale, shift,
                          table, edges, v_nodes, bary)
                w = width * dt[node] / np.pi
                for col in range(n_cols):
                    term = w * value[col]
                    for _ in range(powers[col, 0]):  # small integer powers: no pow() call
                        term *= cos_phi
                    for _ in range(powers[col, 1]):
                        term *= sin_phi
                    out[m, col] += term
    return out


class _PiecewiseInterpolant:
    """Nodes of a barycentric Chebyshev interpolant on ``[-half_range, half_range]``.

    Pieces end at the kinks inside the range, and are graded towards an end when a
    kink lies just beyond it; each piece uses the clustering map
    ``x = lo + width*cluster(v)``, so square-root behaviour at its ends is analytic in ``v``.
    """

    def __init__(self, half_range, kinks, nodes):
        inside = kinks[np.abs(kinks) < half_range]
        edges = [np.array([-half_range, half_range]), inside]
        for sign in (1.0, -1.0):
            gap = sign * kinks - half_range
            gap = gap[(gap > NEAR_MISS_FLOOR * half_range) & (gap < NEAR_MISS_RANGE * half_range)]
            if gap.size:
                cuts = np.minimum(gap[:, None] * NEAR_MISS_GRADING ** np.arange(NEAR_MISS_LEVELS),
                                  2 * half_range).ravel()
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
        self.shape = (lo.size, nodes)
