"""Resonant slow flow of a near-commensurate mode pair: phase-locked limit cycles.

The averaging of eq. 2 (sign forcing) and eq. 12 (Heaviside forcing) treats every
modal phase as independent and uniform.  When two modes ``i, j`` satisfy
``r omega_j ~ p omega_i`` for small coprime integers ``p, r``, the combination::

    psi = r theta_j - p theta_i

changes slowly, and averaging over it is no longer justified.  This module averages
over the fast phase only, with ``psi`` held fixed.

Derivation
----------
With ``y_k = A_k cos(theta_k)``, ``ydot_k = -omega_k A_k sin(theta_k)`` and
``theta_k = omega_k t + phi_k``, variation of parameters applied to the modal equation
``ydot_k' + beta omega_k^2 ydot_k + omega_k^2 y_k = Phi_nk f`` gives exactly::

    dA_k/dt = -(Phi_nk f - beta omega_k^2 ydot_k) sin(theta_k) / omega_k,
    A_k dphi_k/dt = -(Phi_nk f - beta omega_k^2 ydot_k) cos(theta_k) / omega_k.

The damping term averages to ``-d_k A_k`` (``d_k = beta omega_k^2/2``) in the first line
and to zero in the second.  Both tip forces become functions of the phases: sign
forcing ``f = -eps S`` with ``S = sign(sum_m b_m sin theta_m)``, ``b_m = Phi_nm omega_m A_m``;
Heaviside forcing ``f = -eps H sum_m b_m sin theta_m`` with
``H = H(x0 + sum_m Phi_nm A_m cos theta_m)``.  Writing ``c_k = eps Phi_nk / omega_k``::

    dA_k/dt = -d_k A_k + c_k G_k,        A_k dphi_k/dt = c_k C_k,
    sign:       G_k = <S sin theta_k>,                  C_k = <S cos theta_k>,
    Heaviside:  G_k = sum_m b_m <H sin theta_m sin theta_k>,
                C_k = sum_m b_m <H sin theta_m cos theta_k>,

and ``dpsi/dt = (r omega_j - p omega_i) + r dphi_j/dt - p dphi_i/dt``.  The averages
``< >`` run over the phases that stay fast: every mode outside the pair independently
(as in :class:`saf_core.averaging.slowflow.SlowFlow`), and the pair along the closed curve
``r theta_j - p theta_i = psi`` of the torus, parametrised as ``theta_i = r u``,
``theta_j = p u + psi/r`` with ``u`` uniform on ``[0, 2 pi)``.  (With independent phases
the Heaviside cross terms ``m != k`` vanish and ``C_k = 0``: eqs. 2 and 12 return.)

*1:1, closed form.*  For ``p = r = 1`` the pair's contribution to the switching
function is one sinusoid of the fast phase: ``b_i sin theta_i + b_j sin theta_j =
R sin(theta_i + chi)`` with ``R e^{i chi} = b_i + b_j e^{i psi}`` (sign forcing; for
Heaviside the same with ``Phi_n A`` in place of ``b`` and cosines).  The pair then acts
like one mode of amplitude ``R`` whose average ``g = <S sin u>`` (``u = theta_i + chi``)
is the independent-phase average of :mod:`saf_core.averaging.slowflow`, while ``<S cos u> = 0``,
so that::

    G_i = cos(chi) g,   C_i = sin(chi) g,   G_j = cos(psi - chi) g,   C_j = sin(chi - psi) g.

For ``n = 2`` this is ``g = 2/pi``: the whole resonant flow is elementary::

    dA_i/dt = -d_i A_i + (2 c_i/pi) (b_i + b_j cos psi)/R,
    dA_j/dt = -d_j A_j + (2 c_j/pi) (b_j + b_i cos psi)/R,
    dpsi/dt = Delta - (2/pi) (sin psi / R) (c_j b_i / A_j + c_i b_j / A_i).

Under Heaviside forcing the needed averages are ``<H>``, ``<H sin^2 u>`` (the functions
of eq. 18) and ``<H cos 2u> = <H> - 2 <H sin^2 u>``, again from the same machinery.

*Any p:r.*  Along the curve the switching function is a trigonometric polynomial in
``u`` (plus the offset ``x0`` and the contribution ``c`` of the other modes).  Its zeros
-- the kinks -- are the unit-circle roots of the associated algebraic polynomial, so
every average is a sum of exact integrals of ``e^{iku}`` over the intervals between
consecutive zeros.  The other modes' phases, where their amplitudes are non-zero, are
integrated by the periodic trapezoid rule over ``OTHER_MODE_NODES`` points each (the
integrand is continuous there, with square-root kinks; zero amplitudes cost nothing).

Far from resonance ``psi`` rotates at ``~Delta`` and its average over ``[0, 2 pi)`` of the
amplitude equations is the full-torus average, i.e. :class:`SlowFlow` exactly (the
map ``(u, psi) -> (theta_i, theta_j)`` preserves the measure).

A locked state -- a periodic motion with both modes at commensurate frequencies -- is a
critical point ``dA = 0, dpsi = 0`` with both pair amplitudes non-zero.  Near a mode-``i``
limit cycle the partner ``j`` is driven by the ``p``-th harmonic of the tip force and
excites itself through its own share of the switching.  For 1:1 under the sign forcing,
to first order in ``A_j`` (``A_i ~ A_i*``), ``z = A_j e^{i psi}`` obeys
``z' = (-d_j + i Delta) z + i q_ij d_j Im z + 2 c_j/pi``, whose rest point is

    A_j e^{i psi} = (2 c_j/pi) (d_j (1 - q_ij) + i Delta) / (Delta^2 + d_j^2 (1 - q_ij)),

i.e. ``tan psi = Delta/(d_j (1 - q_ij))`` and ``A_j = (2 c_j/pi) sqrt(d_j^2 (1 - q_ij)^2
+ Delta^2) / |Delta^2 + d_j^2 (1 - q_ij)|``, with ``q_ij`` of ``Chain.q_matrix`` (eqs. 6-7
for any pair: chapter 4's ``eq-axial-general``); this is book chapter 8's
``eq-partner-linear`` and ``eq-partner-locked``.  Without the self-excitation
term (``q_ij -> 0``) this would be the driven damped oscillator's
``2 c_j/(pi sqrt(d_j^2 + Delta^2))``, far off for ``q_ij`` near 1 or above.  The
independent-phase theory sets the partner to zero, accurate only while ``Delta >> d_j``.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
from scipy import integrate, optimize

from ..averaging import phase_average as pa
from .kernel import curve_fourier, pair_alone, pair_curve, pair_from_sums
from .._util.results import Results
from .locked import LockedState, ResonantTrajectory
from .pair_averages import heaviside_alone, heaviside_pair_averages, laurent_eval, sign_pair_averages
from .._util.validation import (as_amplitudes, as_choice, as_finite_scalar, as_int,
                                as_mode_pair, as_output_times, as_positive_scalar,
                                as_positive_vector, as_scalar_in, as_time_span)
from ..model.checks import check_chain_forcing
from ..model.chain import Chain
from ..averaging.axial import axial_amplitudes
from ..model.forcing import HeavisideForcing
from ..averaging.slowflow import sign_average, sign_average_two_modes

METHODS = ("auto", "one_to_one", "general")
#: Cap on right-hand-side evaluations per start of the locked-state search (a start
#: that has not converged by then is rarely near a root).
MAX_EVALUATIONS = 120
#: Trapezoid nodes per phase when two or more modes outside the pair are active
#: (general p:r path; one active outside mode gets a kink-split Gauss rule instead).
OTHER_MODE_NODES = 48
#: A unit-circle root of the switching polynomial is accepted within this distance
#: of ``|z| = 1`` (spurious extra cuts are harmless: interval signs come from midpoints).
ROOT_CIRCLE_TOL = 1e-6
#: ``(a, b)`` of the averages ``<H e^{i(a theta_i + b theta_j)}>`` the Heaviside pair needs.
_HEAVISIDE_COMBOS = ((0, 0), (2, 0), (0, 2), (1, 1), (1, -1))


#: Largest ``p`` (and ``r``) of a ratio ``p:r``.  The cost of the general path grows with the
#: order -- measured on the 2-DOF chain of :func:`~saf_core.resonance.two_dof.two_dof_chain`
#: (1.05, 1.5) under Heaviside forcing: ``rhs`` 0.2 ms at 5:4, 21 ms at 13:12, 180 ms at
#: 55:54; the locked-state search 0.8 s at 5:4, 4 s at 13:12, 28 s at 21:20, 240 s at 55:54
#: -- while the locking widths fall with it (0.46 decay rates at 2:1, none found at 3:1, see
#: ``LOCKING_SCAN``).  :func:`~saf_core.resonance.screen.near_resonances` and the screens
#: take ``max_order`` up to this value too, so their search is bounded by it.
MAX_ORDER = 12


def check_order(max_order, name: str = "max_order") -> int:
    """``max_order`` as an integer in ``1..MAX_ORDER``."""
    return as_int(max_order, name, minimum=1, maximum=MAX_ORDER)


#: Largest relative step of :meth:`ResonantSlowFlow.jacobian` (a larger one is no derivative).
MAX_REL_STEP = 1e-2
#: Largest node count of :meth:`ResonantSlowFlow.psi_average` and phase count of the
#: locked-state search (each node or start costs at least one evaluation of the flow).
MAX_PSI_NODES = 4096
MAX_PSI_STARTS = 64


class _LeftDomain(Exception):
    """Raised inside :meth:`ResonantSlowFlow.integrate` when the state leaves the flow's domain."""


def _check_tol(tol) -> float:
    """The residual tolerance of the locked-state search (scaled to 1), as in
    :func:`saf_core.find_critical_points`."""
    return as_scalar_in(tol, "tol", 0.0, 1e-2, closed="right")


def _check_ratio(ratio):
    if isinstance(ratio, (str, bytes)) or np.ndim(ratio) != 1 or len(ratio) != 2:
        raise ValueError(f"`ratio` must be two positive integers (p, r), got {ratio!r}")
    p, r = (as_finite_scalar(v, "ratio") for v in ratio)
    if p != int(p) or r != int(r) or p < 1 or r < 1 or math.gcd(int(p), int(r)) != 1:
        raise ValueError(f"`ratio` must be two coprime positive integers (p, r), got {ratio!r}")
    if max(p, r) > MAX_ORDER:
        raise ValueError(f"`ratio` entries must be at most MAX_ORDER = {MAX_ORDER} (the cost of "
                         f"the resonant averages grows with the order), got {ratio!r}")
    return int(p), int(r)


class ResonantSlowFlow:
    """Averaged equations of a chain with the phase combination of one mode pair held slow.

    Parameters
    ----------
    chain : Chain
    forcing : SignForcing or HeavisideForcing
    modes : (int, int)
        The pair ``(i, j)``, 1-based.
    ratio : (int, int)
        Coprime ``(p, r)`` with ``r omega_j ~ p omega_i``; the slow phase is
        ``psi = r theta_j - p theta_i``.
    detuning : float, optional
        ``Delta`` in ``dpsi/dt``; default the chain's ``r omega_j - p omega_i``.  Overriding
        it explores the locking region at fixed modal data.
    method : {"auto", "one_to_one", "general"}
        ``"auto"``: the 1:1 reduction (closed form) for ``p = r = 1``, else the general
        root-based average.  ``"general"`` also works for 1:1 (used to cross-check).

    Notes
    -----
    The state is ``(A_1..A_n, psi)``; the other modes' phases are averaged as in
    :class:`saf_core.averaging.slowflow.SlowFlow` (eqs. 2, 12).  The phase equation is singular when
    a pair amplitude is zero (the phase of a mode at rest is undefined): :meth:`rhs`
    raises ``ValueError`` there.  See the module docstring for the derivation.

    Examples
    --------
    >>> import numpy as np, saf_core as saf
    >>> ch = saf.Chain([1, 0.01], [1, 0.0115], beta=0.02)
    >>> rf = saf.ResonantSlowFlow(ch, saf.SignForcing(0.02), modes=(1, 2), ratio=(1, 1))
    >>> dA, dpsi = rf.rhs([1.0, 0.1], 0.3)
    >>> dA.shape, bool(np.isfinite(dpsi))
    ((2,), True)
    """

    def __init__(self, chain: Chain, forcing, modes=(1, 2), ratio=(1, 1), detuning=None,
                 method: str = "auto"):
        check_chain_forcing(chain, forcing)
        as_choice(method, "method", METHODS)
        self.chain = chain
        self.forcing = forcing
        self.i, self.j = (m - 1 for m in as_mode_pair(modes, chain.n))
        self.p, self.r = _check_ratio(ratio)
        if method == "one_to_one" and (self.p, self.r) != (1, 1):
            raise ValueError("`method`='one_to_one' needs `ratio`=(1, 1)")
        self.method = ("one_to_one" if (self.p, self.r) == (1, 1) else "general") \
            if method == "auto" else method
        omega = chain.omega
        natural = self.r * omega[self.j] - self.p * omega[self.i]
        self.detuning = natural if detuning is None else as_finite_scalar(detuning, "detuning")
        self.decay = chain.decay_rates
        self._tip = chain.tip
        self._omega = omega
        self._coupling = forcing.eps * self._tip / omega
        self._heaviside = isinstance(forcing, HeavisideForcing)
        self._others = [k for k in range(chain.n) if k not in (self.i, self.j)]
        self._pair_constants = (float(self._tip[self.i]), float(self._tip[self.j]),
                                float(omega[self.i]), float(omega[self.j]))

    @property
    def n(self) -> int:
        """Number of modes of the chain."""
        return self.chain.n

    @property
    def modes(self) -> tuple:
        """The pair ``(i, j)``, 1-based."""
        return (self.i + 1, self.j + 1)

    @property
    def ratio(self) -> tuple:
        """The ratio ``(p, r)``: ``r omega_j ~ p omega_i``."""
        return (self.p, self.r)

    def with_detuning(self, detuning: float) -> "ResonantSlowFlow":
        """The same flow with ``Delta`` replaced."""
        return ResonantSlowFlow(self.chain, self.forcing, self.modes, self.ratio, detuning,
                                self.method)

    # -- averages -------------------------------------------------------------------
    def averages(self, A, psi):
        """``(G, C)``: ``G`` (n,) and the pair's ``C_i, C_j`` of the module docstring."""
        A = np.asarray(A, dtype=float)
        if self.method == "one_to_one":
            return self._one_to_one(A, float(psi))
        return self._general(A, float(psi))

    def _one_to_one(self, A, psi):
        i, j, others = self.i, self.j, self._others
        G = np.zeros(self.n)
        C = np.zeros(2)
        if self._heaviside:
            p = A * self._tip
            b = p * self._omega
            P = abs(p[i] + p[j] * np.exp(1j * psi))
            amps = np.abs(p[others])
            h0, hs, h_other = self._heaviside_terms(P, amps)
            G[i], G[j], C[0], C[1] = heaviside_pair_averages(p[i], p[j], b[i], b[j], psi,
                                                              h0, h0 - 2 * hs)
            G[others] = b[others] * h_other
            return G, C
        b = A * self._tip * self._omega
        R = abs(b[i] + b[j] * np.exp(1j * psi))
        contrib = np.concatenate([[R], np.abs(b[others])])
        if contrib.size == 1:
            g = np.array([2 / np.pi if R > 0 else 0.0])
        elif contrib.size == 2:
            g = np.array(sign_average_two_modes(contrib[0], contrib[1]), dtype=float)
        else:
            g = sign_average(contrib)
        G[i], G[j], C[0], C[1] = sign_pair_averages(b[i], b[j], psi, g[0])
        G[others] = np.sign(b[others]) * g[1:]
        return G, C

    def _heaviside_terms(self, P, amps):
        """``<H>``, ``<H sin^2 u>`` and ``<H sin^2 theta_l>`` with the pair as one mode of amplitude ``P``."""
        x0 = float(self.forcing.x0)
        contrib = np.concatenate([[P], amps])
        if not np.any(contrib > 0):
            rest = 0.5 if x0 == 0 else float(x0 > 0)
            return rest, 0.5 * rest, np.full(amps.size, 0.5 * rest)
        if not np.any(amps > 0):  # the pair alone: the closed forms of eq. 18
            h0, hs = heaviside_alone(P, x0)
            return h0, hs, np.full(amps.size, 0.5 * h0)
        k = int(np.argmax(contrib))
        rest = [m for m in range(contrib.size) if m != k]
        wants = [(0, 0, 0), (0, 0, 2)] + [(m, 0, 2) for m in range(1, contrib.size)]
        cols = []
        for mode, cp, sp in wants:
            if mode == k:
                cols.append(pa.Column(0 if sp == 0 else 1))
            elif sp == 0:
                cols.append(pa.Column(0))
            else:
                cols.append(pa.Column(0, rest.index(mode), cp, sp))
        values = pa.nested_expectation(contrib[rest], pa.HEAVISIDE, contrib[k], x0, cols)
        return values[0], values[1], values[2:]

    def _curve(self, A, psi, shift):
        """Laurent coefficients of the switching function along the curve, in ``u``."""
        i, j = self.i, self.j
        return pair_curve(float(A[i]), float(A[j]), *self._pair_constants, float(psi),
                          self.p, self.r, self._heaviside, float(shift))

    def _outside_rule(self, A, psi, others):
        """Nodes (Q, m) and weights (Q,) over the phases of the active modes outside the pair.

        One such mode: Gauss-Legendre pieces (clustered as in :mod:`saf_core.averaging.phase_average`)
        split where its contribution meets a critical value of the pair's switching function,
        the kinks of the inner average.  Several: the periodic trapezoid rule on a tensor grid.
        """
        m = len(others)
        if m == 0:
            return np.zeros((1, 0)), np.ones(1)
        if m > 1:
            grid = 2 * np.pi * np.arange(OTHER_MODE_NODES) / OTHER_MODE_NODES
            mesh = np.meshgrid(*([grid] * m), indexing="ij")
            phases = np.stack([g.ravel() for g in mesh], axis=1)
            return phases, np.full(phases.shape[0], 1.0 / phases.shape[0])
        k = others[0]
        coef = self._curve(A, psi, 0.0)
        K = (coef.size - 1) // 2
        slope = 1j * np.arange(-K, K + 1) * coef
        base = float(self.forcing.x0) if self._heaviside else 0.0
        cuts = [0.0, 2 * np.pi]
        if np.any(np.abs(slope) > 0):
            roots = np.roots(slope[::-1][np.flatnonzero(np.abs(slope[::-1]) > 1e-300)[0]:])
            crit = np.mod(np.angle(roots[np.abs(np.abs(roots) - 1) < ROOT_CIRCLE_TOL]), 2 * np.pi)
            values, _ = laurent_eval(coef, crit)
            if self._heaviside:
                amp = A[k] * self._tip[k]
                rel = np.clip(-(base + values) / amp, -1, 1)
                angles = np.arccos(rel)
                cuts += list(angles) + list(2 * np.pi - angles)
            else:
                amp = A[k] * self._tip[k] * self._omega[k]
                rel = np.clip(-values / amp, -1, 1)
                angles = np.arcsin(rel)
                cuts += list(np.mod(angles, 2 * np.pi)) + list(np.pi - angles)
        edges = np.unique(np.clip(cuts, 0, 2 * np.pi))
        edges = edges[np.r_[True, np.diff(edges) > 1e-13]]
        t, dt = pa.piece_rule(pa.NODES_PER_PIECE)
        lo, width = edges[:-1], np.diff(edges)
        phases = (lo[:, None] + width[:, None] * t).ravel()
        weights = (width[:, None] * dt).ravel() / (2 * np.pi)
        return phases[:, None], weights

    def _general_freqs(self) -> np.ndarray:
        """Fourier frequencies along the curve that :meth:`_general_pair` needs."""
        p, r = self.p, self.r
        if self._heaviside:
            return np.array([a * r + b * p for a, b in _HEAVISIDE_COMBOS], dtype=np.int64)
        return np.array([r, p, 0], dtype=np.int64)

    def _general(self, A, psi):
        i, j = self.i, self.j
        others = [k for k in self._others if A[k] != 0]
        m = len(others)
        phases, weights = self._outside_rule(A, psi, others)
        base = float(self.forcing.x0) if self._heaviside else 0.0
        if self._heaviside:
            amp_o = A[others] * self._tip[others]
            shifts = base + np.cos(phases) @ amp_o if m else np.array([base])
        else:
            b_o = A[others] * self._tip[others] * self._omega[others]
            shifts = np.sin(phases) @ b_o if m else np.array([0.0])
        freqs = self._general_freqs()
        sums = np.zeros(len(freqs), dtype=complex)
        other_w = np.zeros(m)
        for q, shift in enumerate(shifts):
            W = curve_fourier(self._curve(A, psi, shift), self._heaviside, freqs,
                               ROOT_CIRCLE_TOL) * weights[q]
            sums += W
            if m:
                mean = W[0].real if self._heaviside else W[2].real
                trig = np.sin(phases[q]) ** 2 if self._heaviside else np.sin(phases[q])
                other_w += mean * trig
        G = np.zeros(self.n)
        C = np.zeros(2)
        G[i], G[j], C[0], C[1] = self._general_pair(sums, A[i], A[j], psi)
        if self._heaviside:
            G[others] = A[others] * self._tip[others] * self._omega[others] * other_w
        else:
            G[others] = other_w
        return G, C

    def _general_pair(self, sums, a_i, a_j, psi):
        """``G_i, G_j, C_i, C_j`` of the pair from the curve's Fourier weights ``sums`` (at
        :meth:`_general_freqs`), the pair amplitudes ``a_i, a_j`` and the slow phase."""
        tip_i, tip_j, w_i, w_j = self._pair_constants
        return pair_from_sums(sums, float(a_i), float(a_j), tip_i, tip_j, w_i, w_j,
                              float(psi), self.r, self._heaviside)

    # -- right-hand side ------------------------------------------------------------
    def rhs(self, A, psi):
        """``(dA/dt (n,), dpsi/dt)`` at amplitudes ``A`` (n,) and slow phase ``psi``."""
        A = as_amplitudes(A, self.n)
        if A.ndim != 1:
            raise ValueError(f"`A` must have shape ({self.n},), got {A.shape}")
        psi = as_finite_scalar(psi, "psi")
        if A[self.i] == 0 or A[self.j] == 0:
            raise ValueError("`A`: the slow phase is undefined when an amplitude of the pair is zero")
        G, C = self.averages(A, psi)
        dA = -self.decay * A + self._coupling * G
        with np.errstate(all="ignore"):     # a tiny pair amplitude: refused just below
            rate = self._slow_phase_rate(A[self.i], A[self.j], C[0], C[1])
        if not (math.isfinite(rate) and np.all(np.isfinite(dA))):
            raise ValueError(f"`A`: the slow phase rate is not finite at the pair amplitudes "
                             f"{A[self.i]:.3g}, {A[self.j]:.3g} (too close to zero)")
        return dA, rate

    def _slow_phase_rate(self, a_i, a_j, C_i, C_j) -> float:
        """``dpsi/dt``: the detuning plus the forcing's phase drifts ``c C / A`` of the pair."""
        c_i, c_j = self._coupling[self.i], self._coupling[self.j]
        return float(self.detuning + self.r * (c_j * C_j / a_j) - self.p * (c_i * C_i / a_i))

    def _stacked(self, x):
        dA, dpsi = self.rhs(x[:-1], x[-1])
        return np.append(dA, dpsi)

    def jacobian(self, A, psi, rel_step=1e-6):
        """Jacobian of ``(dA, dpsi)`` with respect to ``(A_1..A_n, psi)``, shape (n+1, n+1),
        by central differences of :meth:`rhs` with steps ``rel_step`` (in ``(0, 0.01]``)
        times the largest amplitude, and ``rel_step`` in ``psi``."""
        A = as_amplitudes(A, self.n)
        x = np.append(A, as_finite_scalar(psi, "psi"))
        rel_step = as_scalar_in(rel_step, "rel_step", 0.0, MAX_REL_STEP, closed="right")
        h = np.full(x.size, rel_step * max(np.abs(A).max(), 1e-300))
        h[-1] = rel_step
        if not np.all(h > 0):
            raise ValueError(f"`rel_step` {rel_step!r} is too small for the amplitudes {A.tolist()}")
        J = np.empty((x.size, x.size))
        for k in range(x.size):
            e = np.zeros(x.size)
            e[k] = h[k]
            J[:, k] = (self._stacked(x + e) - self._stacked(x - e)) / (2 * h[k])
        return J

    def integrate(self, A0, psi0, t_span, t_eval=None, rtol=1e-8, atol=None):
        """Integrate ``(A, psi)`` from ``(A0, psi0)`` over ``t_span`` (``solve_ivp``, RK45)."""
        A0 = as_amplitudes(A0, self.n, "A0")
        if A0.ndim != 1:
            raise ValueError(f"`A0` must have shape ({self.n},), got {A0.shape}")
        psi0 = as_finite_scalar(psi0, "psi0")
        try:
            self.rhs(A0, psi0)          # a start where the slow phase is undefined
        except ValueError as exc:
            raise ValueError(str(exc).replace("`A`", "`A0`", 1)) from None
        t_span = as_time_span(t_span)
        t_eval = as_output_times(t_eval, t_span)
        rtol = as_scalar_in(rtol, "rtol", 0.0, 1.0)
        scale = max(1.0, float(np.max(np.abs(A0))))
        if atol is None:
            atol = np.append(np.full(self.n, 1e-11 * scale), 1e-9)
        elif np.ndim(atol) == 0:
            atol = as_positive_scalar(atol, "atol")
        else:
            atol = as_positive_vector(atol, "atol", length=self.n + 1)

        def fun(t, y):
            try:
                return self._stacked(y)
            except ValueError:      # a pair amplitude reached zero, or a trial step overflowed
                raise _LeftDomain from None

        try:
            with np.errstate(over="ignore", invalid="ignore"):
                sol = integrate.solve_ivp(fun, t_span, np.append(A0, psi0), t_eval=t_eval,
                                          rtol=rtol, atol=atol, method="RK45")
        except _LeftDomain:
            return ResonantTrajectory(
                t=np.array([t_span[0]]), A=A0[:, None], psi=np.array([psi0]), success=False,
                message="stopped: the state left the domain of the resonant flow (a pair "
                        "amplitude reached zero, or a step overflowed); a shorter `t_span` "
                        "or a smaller `rtol` may help")
        y = np.asarray(sol.y, dtype=float).reshape(self.n + 1, -1)   # t_eval=[]: no columns
        return ResonantTrajectory(t=np.asarray(sol.t, dtype=float), A=y[:-1], psi=y[-1],
                                  success=bool(sol.success), message=sol.message)

    def psi_average(self, A, nodes: int = 256):
        """Mean of ``dA/dt`` over ``psi`` uniform on ``[0, 2 pi)`` (midpoint rule): the
        independent-phase slow flow of eqs. 2/12 when the phases are not locked."""
        nodes = as_int(nodes, "nodes", minimum=1, maximum=MAX_PSI_NODES)
        psis = 2 * np.pi * (np.arange(nodes) + 0.5) / nodes
        return np.mean([self.rhs(A, s)[0] for s in psis], axis=0)

    # -- locked states ----------------------------------------------------------------
    def amplitude_scale(self) -> np.ndarray:
        """Reference amplitude per mode: its single-mode cycle, else the forcing's scale."""
        a = axial_amplitudes(self.chain, self.forcing)
        if self._heaviside:
            fallback = 2 * abs(self.forcing.x0) / self._tip
        else:
            fallback = 4 * self.forcing.eps * self._tip / (self.chain.beta * np.pi * self._omega**3)
        return np.where(np.isfinite(a), a, fallback)

    def _pair_system(self):
        """Scaled residual of the pair's ``(A_i, A_j, psi)`` with the other modes at rest.

        The locked-state search evaluates it tens of thousands of times per chain, so it
        skips :meth:`rhs`'s array work: 1:1 pairs average in scalar closed form, other
        ratios with one Fourier pass along the pair's curve (no outer rule: nothing else
        moves)."""
        i, j = self.i, self.j
        sc = self.amplitude_scale()[[i, j]]
        rate = max(self.decay[i], self.decay[j])
        s_i, s_j = float(sc[0]), float(sc[1])
        d_i, d_j = float(self.decay[i]), float(self.decay[j])
        c_i, c_j = float(self._coupling[i]), float(self._coupling[j])
        averages = (self._one_to_one_pair_averages() if self.method == "one_to_one"
                    else self._general_pair_averages())

        def pair_rhs(x):
            a_i, a_j, psi = float(x[0]) * s_i, float(x[1]) * s_j, float(x[2])
            if not (math.isfinite(a_i) and math.isfinite(a_j) and math.isfinite(psi)):
                raise ValueError("a trial point left the finite range")   # as rhs() would
            if a_i == 0 or a_j == 0:
                return np.full(3, 1e3)
            G_i, G_j, C_i, C_j = averages(a_i, a_j, psi)
            return np.array([(-d_i * a_i + c_i * G_i) / (d_i * s_i),
                             (-d_j * a_j + c_j * G_j) / (d_j * s_j),
                             self._slow_phase_rate(a_i, a_j, C_i, C_j) / rate])

        return pair_rhs, sc

    def _one_to_one_pair_averages(self):
        """``(a_i, a_j, psi) -> G_i, G_j, C_i, C_j`` of a 1:1 pair alone, in scalar closed form."""
        tip_i, tip_j, w_i, w_j = self._pair_constants
        x0 = float(self.forcing.x0) if self._heaviside else 0.0

        def heaviside(a_i, a_j, psi):
            p_i, p_j = a_i * tip_i, a_j * tip_j
            h0, hs = heaviside_alone(math.hypot(p_i + p_j * math.cos(psi),
                                                 p_j * math.sin(psi)), x0)
            return heaviside_pair_averages(p_i, p_j, p_i * w_i, p_j * w_j, psi,
                                            h0, h0 - 2 * hs)

        def sign(a_i, a_j, psi):
            b_i, b_j = a_i * tip_i * w_i, a_j * tip_j * w_j
            R = math.hypot(b_i + b_j * math.cos(psi), b_j * math.sin(psi))
            return sign_pair_averages(b_i, b_j, psi, 2 / math.pi if R > 0 else 0.0)

        return heaviside if self._heaviside else sign

    def _general_pair_averages(self):
        """``(a_i, a_j, psi) -> G_i, G_j, C_i, C_j`` of a ``p:r`` pair alone (one compiled
        :func:`curve_fourier` pass, as :meth:`_general` with no other mode active)."""
        tip_i, tip_j, w_i, w_j = self._pair_constants
        p, r, heaviside = self.p, self.r, self._heaviside
        base = float(self.forcing.x0) if heaviside else 0.0
        freqs = self._general_freqs()

        def averages(a_i, a_j, psi):
            return pair_alone(a_i, a_j, tip_i, tip_j, w_i, w_j, psi, p, r, heaviside, base,
                              freqs, ROOT_CIRCLE_TOL)

        return averages

    def _solve(self, pair_rhs, start, tol):
        """Root from ``start`` (scaled), signs folded into ``psi``; None if it fails."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            try:
                sol = optimize.root(pair_rhs, start, method="hybr",
                                    options={"xtol": 1e-12, "maxfev": MAX_EVALUATIONS})
            except ValueError:
                return None
        x = sol.x.copy()
        if not np.all(np.isfinite(x)) or np.max(np.abs(pair_rhs(x))) > tol:
            return None
        if np.any(np.abs(x[:2]) < 1e-7) or np.any(np.abs(x[:2]) > 20):
            return None
        # fold signs into the phases: -A_i is theta_i + pi, -A_j is theta_j + pi
        if x[0] < 0:
            x[0], x[2] = -x[0], x[2] - self.p * np.pi
        if x[1] < 0:
            x[1], x[2] = -x[1], x[2] + self.r * np.pi
        x[2] = float(np.mod(x[2], 2 * np.pi))
        return x

    def locked_points(self, n_psi: int = 6, tol: float = 1e-10) -> Results:
        """Phase-locked critical points (both pair amplitudes non-zero, other modes at rest).

        Multi-start ``scipy.optimize.root`` on the pair's ``(A_i, A_j, psi)`` from a grid of
        amplitude fractions of :meth:`amplitude_scale` and ``n_psi`` phases; stability from
        the eigenvalues of :meth:`jacobian` (all ``n + 1`` directions).

        Returns
        -------
        Results of LockedState, sorted by dominant mode then partner share.
        """
        n_psi = as_int(n_psi, "n_psi", minimum=1, maximum=MAX_PSI_STARTS)
        tol = _check_tol(tol)
        pair_rhs, sc = self._pair_system()
        fractions = (0.05, 0.3, 1.0)
        starts = self._forced_partner_starts(sc)
        starts += [(a, b, s) for a in fractions for b in fractions if max(a, b) == 1.0 or a == b
                   for s in 2 * np.pi * np.arange(n_psi) / n_psi]
        found = []
        for start in starts:
            x = self._solve(pair_rhs, start, tol)
            if x is None or any(np.allclose(x[:2], y[:2], rtol=1e-6, atol=1e-9)
                                and abs(np.angle(np.exp(1j * (x[2] - y[2])))) < 1e-6 for y in found):
                continue
            found.append(x)
        states = [self._make_state(x[:2] * sc, x[2]) for x in found]
        return Results(sorted(states, key=lambda s: (s.dominant, s.partner_share)))

    def _forced_partner_starts(self, sc):
        """Scaled starts on each mode's cycle with its partner at the driven response of the
        1:1 estimate (module docstring): ``tan(psi) = Delta/d_p``, ``A_p = 2 c_p cos(psi)/(pi d_p)``."""
        scale = self.amplitude_scale()
        starts = []
        for dom, partner, slot in ((self.i, self.j, 1), (self.j, self.i, 0)):
            d_p = self.decay[partner]
            psi = math.atan2(self.detuning, d_p)
            a_p = abs(2 * self._coupling[partner] * math.cos(psi) / (np.pi * d_p))
            x = [1.0, 1.0, psi]
            x[slot] = a_p / sc[slot]
            x[1 - slot] = scale[dom] / sc[1 - slot]
            starts.append(tuple(x))
        return starts

    def locked_point_near(self, A, psi, tol: float = 1e-10):
        """The locked state reached by Newton-type iteration from a guess ``(A, psi)``
        (pair amplitudes of ``A`` used), or None.  For continuation along a parameter."""
        A = as_amplitudes(A, self.n)
        tol = _check_tol(tol)
        pair_rhs, sc = self._pair_system()
        x = self._solve(pair_rhs, [A[self.i] / sc[0], A[self.j] / sc[1],
                                   as_finite_scalar(psi, "psi")], tol)
        return None if x is None else self._make_state(x[:2] * sc, x[2])

    def _make_state(self, pair_amplitudes, psi) -> LockedState:
        A = np.zeros(self.n)
        A[[self.i, self.j]] = pair_amplitudes
        eig = np.linalg.eigvals(self.jacobian(A, psi))
        eig = eig[np.argsort(np.real(eig))]
        re = np.real(eig)
        stable = bool(np.all(re < 0))
        kind = "node" if stable else ("source" if np.all(re > 0) else "saddle")
        big, small = (self.i, self.j) if A[self.i] >= A[self.j] else (self.j, self.i)
        return LockedState(amplitudes=A, psi=float(psi), eigenvalues=eig, stable=stable, kind=kind,
                           dominant=big + 1, partner=small + 1,
                           partner_share=float(A[small] / A[big]), modes=self.modes,
                           ratio=self.ratio)
