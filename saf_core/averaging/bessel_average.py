"""Phase averages as one-dimensional Bessel-product integrals (cost polynomial in n).

For independent uniform phases, ``E[exp(i t a sin(theta))] = J0(a t)`` and
``E[exp(i t a sin(theta)) sin(theta)] = i J1(a t)``, so the averages of eq. 2 follow
from ``sign(u) = (2/pi) int_0^inf sin(u t) dt/t``::

    G_i(a) = (2/pi) int_0^inf J1(a_i t) prod_{j!=i} J0(a_j t) dt/t.

For eq. 12, ``E[exp(i t p cos(theta)) sin^2(theta)] = (J0 + J2)(p t)/2 = J1(p t)/(p t)``
and ``H(u) = 1/2 + (1/pi) int_0^inf sin(u t) dt/t`` give::

    P_i(p) = 1/4 + (1/pi) int_0^inf sin(x0 t) [J1(p_i t)/(p_i t)] prod_{j!=i} J0(p_j t) dt/t.

The amplitude derivatives are integrals of the same kind (``dJ0(a t)/da = -t J1(a t)``,
``d[J1(z)/z]/dz = -J2(z)/z``), so the Jacobian comes from the same nodes.

Every integral is split at ``T``.  On ``[0, T]`` the integrand is entire with bounded
frequency ``Omega = sum a_j (+ |x0|)``: composite Gauss-Legendre panels of fixed
``Omega * width``.  The tail is handled in one of two ways, chosen per call by cost:

* **truncation** -- ``T`` where a bound on the integrand's envelope (``|J0(z)| <=
  sqrt(2/(pi z))``) makes the dropped tail smaller than the tolerance.  Cheap for
  many modes, whose product decays like ``t^(-n/2)``.
* **asymptotic contour tail** -- ``T = TAIL_Z / min(a)``; beyond it every Bessel
  factor is replaced by its Hankel expansion, which splits the product into
  ``2^n`` terms ``exp(i omega_s t) * (algebraic in t)`` with ``omega_s = sum +-a_j``.
  Each term is integrated along the ray ``t = T (1 + i v)`` of the half plane where
  it decays (a trapezoid rule in ``log v``), which treats oscillating and
  non-oscillating (tangent, ``omega_s ~ 0``) terms alike.  Exponential in ``n``,
  so only used for few modes.

Everything here works on positive contributions; zero ones are removed by the
caller (their factor ``J0(0) = 1``).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import njit
from scipy import special

#: Gauss-Legendre nodes per head panel and the panel width in units of 1/Omega.
PANEL_NODES = 20
PANEL_PHASE = 14.0
#: Hankel expansion terms and the smallest argument where the tail uses them: the
#: first neglected term is ~4e-13 relative at |z| = TAIL_Z (a_16(0) ~ 6e6).
HANKEL_TERMS = 16
TAIL_Z = 16.0
#: Trapezoid rule on the tail contour ``t = T (1 + i v)`` after the double-exponential
#: map ``v = exp((pi/2) sinh(s))``, ``s`` in CONTOUR_S with step CONTOUR_STEP.
CONTOUR_S = (-4.6, 4.6)
CONTOUR_STEP = 0.11
#: Terms decayed below exp(-CONTOUR_CUTOFF) on the contour are skipped.
CONTOUR_CUTOFF = 40.0
#: sup_z sqrt(z)|J1(z)| (first maximum); sqrt(z)|J0(z)| < sqrt(2/pi) for all z > 0.
J1_ENVELOPE = 0.8247
J0_ENVELOPE = np.sqrt(2 / np.pi)
#: Default absolute accuracy of the averages (rhs) and of their derivatives (in units
#: of 1/max(a)); the forcing-term targets are 1e-9 and ~1e-8.
RHS_TOL = 1e-11
JAC_TOL = 1e-10
#: Modes beyond which the contour tail (2^n terms) is never tried.
MAX_TAIL_MODES = 12
#: Contributions below this fraction of the largest are treated to first order:
#: ``G_j = D a_j`` (``P_j`` at ``p_j = 0``), no effect on the others (error ~ ratio^2).
TINY_RATIO = 1e-6
#: For the Jacobian only, if the integrals would cost more than JAC_COST_LIMIT (a small
#: contribution stretches the head as 1/min(a)), the first-order treatment is widened
#: through these ratios (cross derivatives along them are then dropped, an error of
#: order ratio^(1/2) or less in those entries; enough for Newton steps, and the points
#: located by :func:`saf_core.find_critical_points` have no such components).
JAC_TINY_RATIOS = (TINY_RATIO, 1e-5, 1e-4, 1e-3, 1e-2)
JAC_COST_LIMIT = 3e4
#: The same widening for the averages themselves, beyond RHS_COST_LIMIT and only up to
#: 1e-4 (measured error <= 7e-10 there).  :func:`saf_core.averaging.slowflow.general_path` sends
#: such cases to the nested quadrature when there are at most 6 active modes.
RHS_TINY_RATIOS = (TINY_RATIO, 1e-5, 1e-4)
RHS_COST_LIMIT = 1.5e5


def hankel_coefficients(nu: float, terms: int = HANKEL_TERMS) -> np.ndarray:
    """``a_k(nu)`` of ``H^(1)_nu(z) ~ sqrt(2/(pi z)) e^{i(z - nu pi/2 - pi/4)} sum_k i^k a_k / z^k``."""
    c = np.ones(terms)
    for k in range(1, terms):
        c[k] = c[k - 1] * (4 * nu * nu - (2 * k - 1) ** 2) / (8 * k)
    return c


_HANKEL = np.array([hankel_coefficients(nu) for nu in (0.0, 1.0, 2.0)])


@lru_cache(maxsize=4)
def _gauss_panel(nodes: int):
    x, w = np.polynomial.legendre.leggauss(nodes)
    return (x + 1) / 2, w / 2


@lru_cache(maxsize=4)
def _contour_nodes(lo: float, hi: float, step: float):
    s = np.arange(lo, hi + step / 2, step)
    v = np.exp(np.pi / 2 * np.sinh(s))
    return v, step * v * np.pi / 2 * np.cosh(s)


def head_nodes(T: float, omega: float):
    """Composite Gauss-Legendre nodes and weights on ``[0, T]`` for frequencies up to ``omega``."""
    panels = max(1, int(np.ceil(T * omega / PANEL_PHASE)))
    x, w = _gauss_panel(PANEL_NODES)
    width = T / panels
    lo = width * np.arange(panels)
    return (lo[:, None] + width * x[None, :]).ravel(), np.tile(width * w, panels)


def truncation_point(a, extra_power: float, tol: float, j1_factors: int = 2, scale: float = 1.0) -> float:
    """``T`` beyond which ``scale * int_T^inf t^-extra_power prod_j |B_j(a_j t)| dt < tol``.

    Uses ``|J0(z)| <= sqrt(2/(pi z))`` and ``|J1(z)|, |J2(z)| <= J1_ENVELOPE/sqrt(z)``
    (``j1_factors`` of them) for the factors with ``a_j T >= 2/pi`` and ``|B| <= 1`` for
    the others: the bound is ``C T^(1 - mu)/(mu - 1)`` with ``mu = (#large)/2 + extra_power``.
    """
    a = np.sort(np.asarray(a, float))[::-1]
    for large in range(a.size, 0, -1):
        b = a[:large]
        mu = large / 2 + extra_power
        if mu <= 1.05:
            return np.inf
        log_c = (np.sum(0.5 * np.log(2 / (np.pi * b))) + j1_factors * np.log(J1_ENVELOPE / J0_ENVELOPE)
                 + np.log(scale))
        T = float(np.exp((log_c - np.log(tol * (mu - 1))) / (mu - 1)))  # C T^(1-mu)/(mu-1) = tol
        if b[-1] * T >= 2 / np.pi:
            return T
    return np.inf


# ---------------------------------------------------------------------------
# compiled kernels
# ---------------------------------------------------------------------------

@njit(cache=True)
def _head(t, w, j0, j1, j2, x0, heaviside, e1, e2, e0, want_jac):
    """Gauss sums of the head integrands on ``[0, T]``.

    ``U1[i] = sum w f(t) t^e1 J1_i prod_{j!=i} J0_j``, ``U11[i,k]`` the same with
    ``t^e2 J1_i J1_k prod_{j!=i,k} J0_j``, ``U2[i]`` with ``t^e2 J2_i prod_{j!=i} J0_j``
    and ``U0 = sum w f(t) t^e0 prod_j J0_j``; ``f = 1/t`` or ``sin(x0 t)/t``.
    """
    m, nodes = j0.shape
    U1 = np.zeros(m)
    U11 = np.zeros((m, m))
    U2 = np.zeros(m)
    U0 = 0.0
    prefix = np.empty(m + 1)
    suffix = np.empty(m + 1)
    for q in range(nodes):
        tq = t[q]
        f = w[q] / tq
        if heaviside:
            f *= np.sin(x0 * tq)
        prefix[0] = 1.0
        for j in range(m):
            prefix[j + 1] = prefix[j] * j0[j, q]
        suffix[m] = 1.0
        for j in range(m - 1, -1, -1):
            suffix[j] = suffix[j + 1] * j0[j, q]
        f1 = f * tq**e1
        for i in range(m):
            U1[i] += f1 * j1[i, q] * prefix[i] * suffix[i + 1]
        U0 += f * tq**e0 * prefix[m]
        if want_jac:
            f2 = f * tq**e2
            for i in range(m):
                U2[i] += f2 * j2[i, q] * prefix[i] * suffix[i + 1]
                middle = 1.0
                for k in range(i + 1, m):
                    value = f2 * j1[i, q] * j1[k, q] * prefix[i] * middle * suffix[k + 1]
                    U11[i, k] += value
                    U11[k, i] += value
                    middle *= j0[k, q]
    return U1, U11, U2, U0


@njit(cache=True)
def _series(coef, z, sign):
    """``sum_k (sign*i)^k coef[k] / z^k`` by Horner in ``1/z``."""
    u = (1j * sign) / z
    out = 0.0 + 0.0j
    for k in range(coef.size - 1, -1, -1):
        out = out * u + coef[k]
    return out


@njit(cache=True)
def _tail(a, T, x0, heaviside, e1, e2, e0, want_jac, v, dv, hankel, cutoff):
    """Asymptotic tail ``int_T^inf`` of the same integrands as :func:`_head`.

    Each Bessel factor is ``sqrt(2/(pi z)) Re[e^{i(z - phi)} h^+(z)]``; the product
    (and ``sin(x0 t)`` for Heaviside) expands into terms ``e^{i omega_s t} A_s(t)``
    over sign vectors ``s``.  Terms ``s`` and ``-s`` are conjugate on the real axis,
    so the tail is ``2 Re`` of the sum over the representative with ``omega_s >= 0``,
    integrated on ``t = T (1 + i v)`` where it decays like ``exp(-omega_s T v)``.
    """
    m = a.size
    factors = m + (1 if heaviside else 0)
    count = 1 << (factors - 1)  # last factor's sign fixed to +1: one of each conjugate pair
    U1 = np.zeros(m, dtype=np.complex128)
    U11 = np.zeros((m, m), dtype=np.complex128)
    U2 = np.zeros(m, dtype=np.complex128)
    U0 = 0.0 + 0.0j
    h0 = np.empty((2, m), dtype=np.complex128)  # [sign +, sign -]
    r1 = np.empty((2, m), dtype=np.complex128)  # J1/J0 ratio incl. phase
    r2 = np.empty((2, m), dtype=np.complex128)
    freq = np.empty(factors)
    for j in range(m):
        freq[j] = a[j]
    if heaviside:
        freq[m] = x0
    log_amp = 0.0
    for j in range(m):
        log_amp += 0.5 * np.log(2.0 / (np.pi * a[j]))
    # each factor is half a sum of two exponentials, sin(x0 t) = (e^{i x0 t} - e^{-i x0 t})/(2i) too
    amp = np.exp(log_amp) * 0.5**factors
    half_power = 0.5 * m + 1.0  # t^-(m/2) from the Bessel factors, 1/t from the weight
    for q in range(v.size):
        t = T * (1.0 + 1j * v[q])
        weight = 1j * T * dv[q]
        for s in range(2):
            sign = 1.0 if s == 0 else -1.0
            for j in range(m):
                z = a[j] * t
                b0 = _series(hankel[0], z, sign)
                h0[s, j] = b0
                r1[s, j] = (-1j * sign) * _series(hankel[1], z, sign) / b0
                r2[s, j] = -_series(hankel[2], z, sign) / b0
        base = weight * amp * np.exp(-half_power * np.log(t))
        t1 = t**e1
        t2 = t**e2
        t0 = t**e0
        for code in range(count):
            omega = 0.0
            for j in range(factors):
                bit = (code >> j) & 1 if j < factors - 1 else 0
                omega += freq[j] if bit == 0 else -freq[j]
            # the representative decaying in the upper half plane
            flip = omega < 0.0
            if flip:
                omega = -omega
            decay = omega * T * v[q]
            if decay > cutoff:
                continue
            phase = 0.0
            prod = 1.0 + 0.0j
            for j in range(m):
                bit = (code >> j) & 1 if j < factors - 1 else 0
                s = bit ^ (1 if flip else 0)
                prod *= h0[s, j]
                phase -= (0.25 * np.pi) if s == 0 else (-0.25 * np.pi)
            if heaviside:
                # sin factor: e^{+i x0 t}/(2i) for sign +, -e^{-i x0 t}/(2i) for sign -
                phase -= 0.5 * np.pi if not flip else -0.5 * np.pi
            term = base * prod * np.exp(1j * (omega * t + phase))
            U0 += term * t0
            for i in range(m):
                bit_i = (code >> i) & 1 if i < factors - 1 else 0
                si = bit_i ^ (1 if flip else 0)
                U1[i] += term * t1 * r1[si, i]
                if want_jac:
                    U2[i] += term * t2 * r2[si, i]
                    for k in range(i + 1, m):
                        bit_k = (code >> k) & 1 if k < factors - 1 else 0
                        sk = bit_k ^ (1 if flip else 0)
                        value = term * t2 * r1[si, i] * r1[sk, k]
                        U11[i, k] += value
                        U11[k, i] += value
    return 2.0 * U1.real, 2.0 * U11.real, 2.0 * U2.real, 2.0 * U0.real


# ---------------------------------------------------------------------------
# driver
# ---------------------------------------------------------------------------

def _plan(a, x0, heaviside, want_jac, tol):
    """Pick the cheaper tail treatment: ``(T, use_tail, cost)``."""
    m = a.size
    omega = a.sum() + (abs(x0) if heaviside else 0.0)
    # exponents of the slowest output (the Jacobian integrands decay one power slower)
    extra = (2.0 if heaviside else 1.0) - (1.0 if want_jac else 0.0)
    T_cut = truncation_point(a, extra, tol, scale=(1 / a.min()) if heaviside else 1.0)
    cost_cut = (T_cut * omega / PANEL_PHASE + 1) * PANEL_NODES * m * (m if want_jac else 1)
    cost_tail = np.inf
    if m <= MAX_TAIL_MODES:
        T_tail = TAIL_Z / a.min()
        v, _ = _contour_nodes(*CONTOUR_S, CONTOUR_STEP)
        factors = m + (1 if heaviside else 0)
        head_cost = (T_tail * omega / PANEL_PHASE + 1) * PANEL_NODES * m * (m if want_jac else 1)
        # terms per node: most decay after a few nodes, the near-tangent ones survive
        cost_tail = head_cost + 2 ** (factors - 1) * v.size * 0.3 * m * (m if want_jac else 1) + v.size * 6 * m
    if cost_tail < cost_cut:
        return T_tail, True, cost_tail
    return T_cut, False, cost_cut


def bessel_integrals(a, *, heaviside=False, x0=0.0, want_jac=False, tol=RHS_TOL):
    """Raw integrals ``U1, U11, U2, U0`` (see :func:`_head`) for positive ``a``."""
    a = np.ascontiguousarray(a, dtype=float)
    e1, e2, e0 = (-1, 0, 0) if heaviside else (0, 1, 1)
    T, use_tail, _ = _plan(a, x0, heaviside, want_jac, tol)
    omega = a.sum() + (abs(x0) if heaviside else 0.0)
    t, w = head_nodes(T, omega)
    z = a[:, None] * t[None, :]
    j0 = special.j0(z)
    j1 = special.j1(z)
    j2 = 2 * j1 / np.where(z > 0, z, 1.0) - j0 if want_jac else j1  # recurrence; jv(2, .) is slower
    out = _head(t, w, j0, j1, j2, float(x0), heaviside, e1, e2, e0, want_jac)
    if use_tail:
        v, dv = _contour_nodes(*CONTOUR_S, CONTOUR_STEP)
        tail = _tail(a, T, float(x0), heaviside, e1, e2, e0, want_jac, v, dv, _HANKEL, CONTOUR_CUTOFF)
        out = tuple(h + r for h, r in zip(out, tail))
    return out


def estimated_cost(a, *, heaviside=False, x0=0.0, want_jac=False, tol=RHS_TOL) -> float:
    """Rough operation count of :func:`bessel_integrals` (for choosing a path)."""
    return _plan(np.asarray(a, float), x0, heaviside, want_jac, tol)[2]


def _split(a, want_jac, tol, heaviside=False, x0=0.0):
    """Positive contributions: those integrated exactly and those treated to first order."""
    a = np.asarray(a, dtype=float)
    positive = np.flatnonzero(a > 0)
    scale = a[positive].max() if positive.size else 1.0
    limit = JAC_COST_LIMIT if want_jac else RHS_COST_LIMIT
    for ratio in JAC_TINY_RATIOS if want_jac else RHS_TINY_RATIOS:
        active = positive[a[positive] >= ratio * scale]
        x = a[active] / scale
        if estimated_cost(x, heaviside=heaviside, x0=x0 / scale, want_jac=want_jac, tol=tol) <= limit:
            break
    return a, active, np.setdiff1d(positive, active), scale


def sign_average(a, *, want_jac=False, tol=RHS_TOL, jac_tol=JAC_TOL):
    """``G(a)`` of eq. 2 for non-negative ``a`` (n,), and ``dG/da`` (n, n) if ``want_jac``.

    Zero contributions drop out of the product (``J0(0) = 1``, ``G_k = 0``); the
    derivative along a zero contribution is the one-sided limit ``dG_k/da_k =
    (1/pi) int_0^inf prod_j J0(a_j t) dt`` (the density of the tip velocity at 0).

    Examples
    --------
    >>> import numpy as np
    >>> from saf_core.averaging.slowflow import sign_average_two_modes
    >>> G = sign_average(np.array([1.0, 0.3]))              # eqs. 3-4 in closed form
    >>> bool(np.allclose(G, sign_average_two_modes(1.0, 0.3), atol=1e-10))
    True
    >>> G, dG = sign_average(np.full(20, 0.5), want_jac=True)  # 20 equal modes
    >>> bool(np.allclose(np.full(20, 0.5) @ dG.T, 0, atol=1e-9))  # homogeneous of degree 0
    True
    """
    a, active, small, scale = _split(a, want_jac, jac_tol if want_jac else tol)
    n = a.size
    x = a[active] / scale  # G is homogeneous of degree 0
    U1, U11, _, U0 = bessel_integrals(x, want_jac=want_jac, tol=jac_tol if want_jac else tol)
    G = np.zeros(n)
    G[active] = 2 / np.pi * U1
    G[small] = U0 / np.pi * a[small] / scale  # first order: the density at zero times a_j
    if not want_jac:
        return G
    dG = np.zeros((n, n))
    block = -2 / np.pi * U11
    block[np.diag_indices(active.size)] = 2 / np.pi * (U0 - U1 / x)  # dJ1(at)/da = t (J0 - J1/(at))
    dG[np.ix_(active, active)] = block
    zero = np.setdiff1d(np.arange(n), active)  # zero and first-order contributions
    dG[zero, zero] = U0 / np.pi
    return G, dG / scale


def heaviside_average(p, x0, *, want_jac=False, tol=RHS_TOL, jac_tol=JAC_TOL):
    """``P(p)`` of eq. 12 for non-negative ``p`` (n,), and ``dP/dp`` (n, n) if ``want_jac``.

    A zero contribution's own average is ``1/4 + (1/2pi) int sin(x0 t) prod J0 dt/t``;
    every derivative along it vanishes (``P`` is even in each ``p_j``).

    Examples
    --------
    >>> import numpy as np
    >>> bool(np.allclose(heaviside_average(np.array([0.3, 0.2, 0.1]), 0.0), 0.25, atol=1e-12))
    True
    """
    p, active, _, scale = _split(p, want_jac, jac_tol if want_jac else tol, True, float(x0))
    n = p.size
    x = p[active] / scale  # P(lambda p, lambda x0) = P(p, x0)
    y0 = float(x0) / scale
    U1, U11, U2, U0 = bessel_integrals(x, heaviside=True, x0=y0, want_jac=want_jac,
                                       tol=jac_tol if want_jac else tol)
    P = np.full(n, 0.25 + U0 / (2 * np.pi))
    P[active] = 0.25 + U1 / (np.pi * x)
    if not want_jac:
        return P
    dP = np.zeros((n, n))
    block = -U11 / (np.pi * x[:, None])
    block[np.diag_indices(active.size)] = -U2 / (np.pi * x)
    dP[np.ix_(active, active)] = block
    return P, dP / scale
