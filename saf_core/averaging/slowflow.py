"""Averaged (slow-flow) amplitude equations of the chain, for any number of modes.

Sign forcing (eq. 2)::

    dA_i/dt = -beta*omega_i**2*A_i/2 + (eps*Phi_ni/omega_i) * G_i(b),
    G_i(b) = E[sign(sum_j b_j sin(theta_j)) sin(theta_i)],   b_j = Phi_nj*omega_j*A_j,

Heaviside forcing (eq. 12; the cross terms average to zero)::

    dA_i/dt = (beta*omega_i**2*A_i/2) * (-1 + 2*q~_i * P_i(p)),
    P_i(p) = E[sin(theta_i)**2 * H(x0 + sum_j p_j cos(theta_j))],   p_j = Phi_nj*A_j,

with independent phases uniform on ``[0, 2*pi)``.  Amplitudes may be signed (the
flow is odd in each ``A_i``, as in the symmetric phase portraits of Fig. 2).

Two general paths compute ``G`` and ``P`` for any ``n``: the nested phase quadrature
of :mod:`saf_core.averaging.phase_average` (fast for few modes or one dominant contribution,
but growing about 3x per mode when contributions are comparable) and the
Bessel-product integrals of :mod:`saf_core.averaging.bessel_average` (cost polynomial in
``n``); ``method="quadrature"`` picks the cheaper one per evaluation.  The Jacobian
is exact: differentiated closed forms, or Bessel-product integrals.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import integrate, special

from . import bessel_average as ba
from . import phase_average as pa
from .._util.validation import (as_amplitudes, as_choice, as_output_times, as_positive_scalar,
                                as_scalar_in, as_time_span)
from ..model.checks import check_chain_forcing
from ..model.chain import Chain
from ..model.forcing import HeavisideForcing, SignForcing

METHODS = ("auto", "closed_form", "quadrature", "nested", "bessel")
#: :meth:`SlowFlow.integrate` stops a trajectory whose amplitudes exceed this many times
#: their natural scale (reported as ``success=False``, never overflowed).
DIVERGENCE_FACTOR = 1e6
#: Loosest accuracy :meth:`SlowFlow.jacobian` accepts (``dG/da`` is of order one in its units).
MAX_JACOBIAN_TOL = 1e-2
#: The general path falls back to the nested quadrature when the Bessel integrals'
#: estimated cost exceeds this (a contribution far below the others stretches their
#: head interval as 1/min(a)) and there are at most NESTED_MAX_MODES active modes.
NESTED_SWITCH_COST = 4e4
NESTED_MAX_MODES = 6
#: With one contribution at least the sum of the others, the nested levels have no
#: reachable kinks and cost ~0.1-0.2 ms per mode: used for three modes (measured 0.80-1.56x
#: the Bessel time there) and whenever the Bessel estimate is higher (this cost is ~1.3 ms).
DOMINANT_SWITCH_COST = 3e4


def elliptic_b(m):
    """``B(m) = (E(m) - (1-m) K(m)) / m``, evaluated without cancellation.

    Carlson form ``R_F(0, 1-m, 1) - R_D(0, 1-m, 1)/3``; ``B(0) = pi/4``, ``B(1) = 1``.
    """
    m = np.asarray(m, dtype=float)
    y = 1.0 - m
    at_one = y <= 0
    y_safe = np.where(at_one, 0.5, y)
    value = special.elliprf(0.0, y_safe, 1.0) - special.elliprd(0.0, y_safe, 1.0) / 3
    return np.where(at_one, 1.0, value)


def sign_average_two_modes(a1, a2):
    """Closed form of ``G_1, G_2`` for two non-negative contributions (eqs. 3-4).

    ``delta = a2/a1``; for ``delta <= 1``: ``G_1 = 4 E(delta^2)/pi^2`` and
    ``G_2 = 4 delta B(delta^2)/pi^2``; for ``delta > 1`` the roles swap.  At
    ``delta = 1`` both equal ``4/pi^2`` (the logarithmic singularity of ``K``
    cancels inside ``B``).
    """
    a1 = np.asarray(a1, dtype=float)
    a2 = np.asarray(a2, dtype=float)
    big = np.maximum(a1, a2)
    small = np.minimum(a1, a2)
    safe_big = np.where(big > 0, big, 1.0)
    r = small / safe_big
    major = 4 / np.pi**2 * special.ellipe(r * r)
    minor = 4 / np.pi**2 * r * elliptic_b(r * r)
    g1 = np.where(a1 >= a2, major, minor)
    g2 = np.where(a1 >= a2, minor, major)
    zero = big == 0
    return np.where(zero, 0.0, g1), np.where(zero, 0.0, g2)


def sign_average_two_modes_jacobian(a1, a2):
    """``dG_i/da_j`` (2, 2) of the closed form of eqs. 3-4, for positive ``a1 != a2``.

    With ``r = small/big``, ``m = r^2`` and ``B`` of :func:`elliptic_b`:
    ``dG_big/dr = 4 r (B - K)/pi^2`` and ``dG_small/dr = 4 (K - B)/pi^2``
    (from ``dE/dm = (E - K)/(2m)``, ``E - K = m (B - K)``).  Singular at ``a1 = a2``,
    where ``K`` diverges.

    Examples
    --------
    >>> J = sign_average_two_modes_jacobian(1.0, 0.4)
    >>> bool(np.allclose(J @ [1.0, 0.4], 0))   # G is homogeneous of degree 0
    True
    """
    a = np.array([a1, a2], dtype=float)
    big, small = (0, 1) if a[0] >= a[1] else (1, 0)
    r = a[small] / a[big]
    K, B = special.ellipk(r * r), elliptic_b(r * r)
    dg_dr = np.empty(2)
    dg_dr[big] = 4 / np.pi**2 * r * (B - K)
    dg_dr[small] = 4 / np.pi**2 * (K - B)
    dr = np.empty(2)
    dr[small], dr[big] = 1 / a[big], -r / a[big]
    return dg_dr[:, None] * dr[None, :]


def general_path(a, heaviside: bool = False, x0: float = 0.0) -> str:
    """``"nested"`` or ``"bessel"``: the cheaper general path for contributions ``a``.

    Few active modes (closed forms inside the nested method), contributions far below
    the others and, when the Bessel integrals would be long, one contribution at least
    the sum of the others go to the nested quadrature; everything else to the Bessel
    integrals, whose cost is polynomial in ``n``.

    Examples
    --------
    >>> general_path(np.array([1.0, 0.8, 0.6, 0.4, 0.3, 0.5, 0.7, 0.9]))
    'bessel'
    >>> general_path(np.array([1.0, 0.6, 1e-4]))   # 1/min(a) would stretch the Bessel head
    'nested'
    """
    active = a[a > 0]
    if active.size <= (1 if heaviside else 2):
        return "nested"
    if heaviside and active.sum() <= abs(x0):
        return "nested"  # the step never switches: no integral to do (and x0/max(a) may overflow)
    scale = active.max()
    active = active[active >= ba.TINY_RATIO * scale]  # the others enter to first order
    if active.size <= (1 if heaviside else 2):
        return "bessel"
    cost = ba.estimated_cost(active / scale, heaviside=heaviside, x0=x0 / scale)
    if active.size <= NESTED_MAX_MODES and cost > NESTED_SWITCH_COST:
        return "nested"
    if 2 * active.max() >= active.sum() and (cost > DOMINANT_SWITCH_COST or active.size <= 3):
        return "nested"  # no kink reachable: the nested levels stay cheap for any n
    return "bessel"


def _columns(n, k, cos_power, sin_power):
    """Columns ``G_i`` (or ``P_i``): mode ``k``'s phase is exact, mode ``i``'s weights the average."""
    others = [j for j in range(n) if j != k]
    cols = [pa.Column(1) if i == k else pa.Column(0, others.index(i), cos_power, sin_power)
            for i in range(n)]
    return others, cols


def rest_fraction(x0: float) -> float:
    """Share of a vanishing orbit spent where the Heaviside force acts: ``H(x0)``, 1/2 at ``x0 = 0``."""
    return 0.5 if x0 == 0 else float(x0 > 0)


def sign_average(a, *, nodes=pa.NODES_PER_PIECE):
    """General-path ``G(a)`` for non-negative contributions ``a`` (n,), any ``n``.

    The largest contribution's phase is integrated in closed form, the others by
    the nested quadrature of :mod:`saf_core.averaging.phase_average`.
    """
    a = np.asarray(a, dtype=float)
    if not np.any(a > 0):
        return np.zeros(a.size)
    k = int(np.argmax(a))
    others, cols = _columns(a.size, k, 1, 0)
    ak = a[k]
    return pa.nested_expectation(a[others], pa.SIGN, ak, 0.0, cols, nodes)


def heaviside_average(p, x0, *, nodes=pa.NODES_PER_PIECE):
    """General-path ``P(p)`` for non-negative contributions ``p`` (n,), any ``n``."""
    p = np.asarray(p, dtype=float)
    if not np.any(p > 0):
        return np.full(p.size, 0.5 * rest_fraction(x0))  # E[sin^2] = 1/2
    k = int(np.argmax(p))
    others, cols = _columns(p.size, k, 0, 2)
    pk = p[k]
    return pa.nested_expectation(p[others], pa.HEAVISIDE, pk, float(x0), cols, nodes)


def heaviside_pair_average(p_i, p_j, x0):
    """``(P_i, P_j)`` of eq. 12 when only two modes move, with tip contributions
    ``p_i, p_j`` (non-negative): the ``i, j`` entries of :func:`heaviside_average` on
    these contributions and zeros elsewhere, bit for bit.

    Examples
    --------
    >>> P = heaviside_pair_average(0.02, 0.05, 0.03)
    >>> bool(np.array_equal(P, heaviside_average(np.array([0.0, 0.02, 0.0, 0.05]), 0.03)[[1, 3]]))
    True
    """
    if not (p_i > 0 and p_j > 0):
        return heaviside_average(np.array([p_i, p_j], dtype=float), x0)
    if p_i >= p_j:  # the larger one's phase in closed form, as heaviside_average does
        return pa.heaviside_pair(p_i, p_j, float(x0))
    return pa.heaviside_pair(p_j, p_i, float(x0))[::-1]


@dataclass
class SlowFlowTrajectory:
    """Result of :meth:`SlowFlow.integrate`: times ``t`` and amplitudes ``A`` (n, len(t))."""

    t: np.ndarray
    A: np.ndarray
    success: bool
    message: str

    def to_frame(self):
        """Table (pandas DataFrame): column ``t``, then ``A1..An``."""
        import pandas as pd

        df = pd.DataFrame(self.A.T, columns=[f"A{i + 1}" for i in range(self.A.shape[0])])
        df.insert(0, "t", self.t)
        return df


class SlowFlow:
    """Averaged amplitude equations of a chain under a discontinuous tip force.

    Parameters
    ----------
    chain : Chain
    forcing : SignForcing or HeavisideForcing
    method : {"auto", "closed_form", "quadrature", "nested", "bessel"}
        ``"auto"`` uses the closed forms where they exist (one mode; two modes under
        sign forcing, eqs. 3-4) and the general path otherwise.  ``"quadrature"`` is the
        general path, choosing per evaluation the cheaper of the nested phase quadrature
        and the Bessel-product integrals (:func:`general_path`); ``"nested"`` and
        ``"bessel"`` force one of them.

    Examples
    --------
    >>> import numpy as np, saf_core as saf
    >>> ch = saf.Chain([1.0], [1.0], beta=0.02)
    >>> sf = saf.SlowFlow(ch, saf.SignForcing(eps=0.02))
    >>> A_star = 4 * 0.02 / (np.pi * 0.02)          # SDOF limit cycle, Section 2.1
    >>> abs(float(sf.rhs([A_star])[0])) < 1e-15
    True
    """

    def __init__(self, chain: Chain, forcing, method: str = "auto"):
        check_chain_forcing(chain, forcing)
        as_choice(method, "method", METHODS)
        has_closed_form = chain.n == 1 or (chain.n == 2 and isinstance(forcing, SignForcing))
        if method == "closed_form" and not has_closed_form:
            raise ValueError("`method`='closed_form' exists only for n = 1, and n = 2 with sign forcing")
        self.chain = chain
        self.forcing = forcing
        self.method = ("closed_form" if has_closed_form else "quadrature") if method == "auto" else method
        self.decay = chain.decay_rates
        self._tip = chain.tip
        self._omega = chain.omega
        if isinstance(forcing, HeavisideForcing):
            self._gain = 2 * chain.q_tilde(forcing.eps)

    @property
    def n(self) -> int:
        """Number of modes (masses) of the chain."""
        return self.chain.n

    # -- right-hand side -----------------------------------------------------------
    def rhs(self, A):
        """``dA/dt`` at amplitudes ``A`` of shape ``(..., n)`` (eq. 2 / eq. 12)."""
        A = as_amplitudes(A, self.n)
        if isinstance(self.forcing, SignForcing):
            return self._sign_rhs(A)
        return self._heaviside_rhs(A)

    def _sign_rhs(self, A):
        b = A * (self._tip * self._omega)
        if self.method == "closed_form":
            a = np.abs(b)
            if self.n == 1:
                g = np.where(a > 0, 2 / np.pi, 0.0)
            else:
                g = np.stack(sign_average_two_modes(a[..., 0], a[..., 1]), axis=-1)
        else:
            flat = np.abs(b).reshape(-1, self.n)
            g = np.array([self._sign_average(row) for row in flat]).reshape(A.shape)
        coupling = self.forcing.eps * self._tip / self._omega
        return -self.decay * A + coupling * np.sign(b) * g

    def _path(self, a, heaviside, x0=0.0):
        if self.method in ("nested", "bessel"):
            # the Bessel integrals need enough active modes for their tails to converge
            if self.method == "bessel" and np.count_nonzero(a) > (1 if heaviside else 2):
                return "bessel"
            return "nested"
        return general_path(a, heaviside, x0)

    def _sign_average(self, a):
        path = self._path(a, False)
        if path == "bessel":
            return ba.sign_average(a)
        active = np.flatnonzero(a > 0)
        if active.size == 2 and self.method != "nested":  # a face of the amplitude space: eqs. 3-4
            g = np.zeros(self.n)
            g[active] = sign_average_two_modes(*a[active])
            return g
        return sign_average(a)

    def heaviside_fraction(self, A):
        """``P_i(A)`` of eq. 12: share of ``sin^2(theta_i)`` spent in the active region."""
        A = as_amplitudes(A, self.n)
        p = np.abs(A * self._tip).reshape(-1, self.n)
        x0 = self.forcing.x0
        return np.array([ba.heaviside_average(row, x0) if self._path(row, True, x0) == "bessel"
                         else heaviside_average(row, x0) for row in p]).reshape(A.shape)

    def _heaviside_rhs(self, A):
        return self._heaviside_rate(A, self.heaviside_fraction(A))

    def _heaviside_rate(self, A, P, modes=slice(None)):
        """Eq. 12 of ``modes`` from their amplitudes ``A`` and fractions ``P``."""
        return self.decay[modes] * A * (-1 + self._gain[modes] * P)

    def plane_rhs(self, x, i: int, j: int):
        """``(dA_i/dt, dA_j/dt)`` at ``A_i, A_j = x`` with every other mode at rest
        (Heaviside forcing; ``i, j`` 0-based).

        Eq. 12 through :func:`heaviside_pair_average`: the value of ``rhs`` on that plane
        by the nested quadrature (the path ``rhs`` takes there unless one contribution is
        tiny against the other), at a fraction of its cost, for root searches on a plane.

        Examples
        --------
        >>> import numpy as np, saf_core as saf
        >>> ch = saf.Chain([1.0, 0.3, 0.2], [1.0, 0.8, 0.5], beta=0.02)
        >>> sf = saf.SlowFlow(ch, saf.HeavisideForcing(eps=0.05, x0=0.03), method="nested")
        >>> bool(np.array_equal(sf.plane_rhs([0.4, 0.7], 0, 2), sf.rhs([0.4, 0.0, 0.7])[[0, 2]]))
        True
        """
        if not isinstance(self.forcing, HeavisideForcing):
            raise ValueError("`plane_rhs` is for HeavisideForcing; use `rhs`")
        x = as_amplitudes(x, 2, "x")
        modes = np.array([i, j])
        p = np.abs(x * self._tip[modes])
        return self._heaviside_rate(x, heaviside_pair_average(p[0], p[1], self.forcing.x0), modes)

    # -- Jacobian ------------------------------------------------------------------
    def jacobian(self, A, *, tol=ba.JAC_TOL):
        """Exact ``d(dA/dt)/dA`` of shape ``(..., n, n)``.

        Sign forcing: ``-diag(decay) + c_i s_i dG_i/da_k s_k Phi_nk omega_k`` with
        ``s = sign(b)``; ``dG`` from the differentiated closed forms (one or two active
        modes, eqs. 3-4) or the Bessel-product integrals.  Along a zero amplitude the
        flow is smooth (odd), and the derivative is the density of the tip velocity at
        zero.  Heaviside forcing: the product rule on eq. 12 with ``dP/dp`` from the
        closed form (one active mode, eq. 18) or the Bessel integrals, to an absolute
        accuracy ``tol`` of ``dG/da`` (``dP/dp``) in units of ``1/max(a)`` (a looser
        ``tol`` is cheaper, e.g. for Newton steps).  The sign-forcing flow is not
        differentiable at the origin: a ``ValueError`` is raised there.
        """
        tol = as_positive_scalar(tol, "tol")
        if tol > MAX_JACOBIAN_TOL:
            raise ValueError(f"`tol` must be at most {MAX_JACOBIAN_TOL:g} (an accuracy of dG/da, "
                             f"which is of order one), got {tol!r}")
        A = as_amplitudes(A, self.n)
        flat = A.reshape(-1, self.n)
        if isinstance(self.forcing, SignForcing):
            if np.any(np.all(flat == 0, axis=1)):
                raise ValueError("`A`: the sign-forcing slow flow is not differentiable at the origin")
            rows = [self._sign_jacobian(row, tol) for row in flat]
        else:
            rows = [self._heaviside_jacobian(row, tol) for row in flat]
        return np.array(rows).reshape(A.shape + (self.n,))

    def _sign_jacobian(self, A, tol):
        speed = self._tip * self._omega
        b = A * speed
        a = np.abs(b)
        s = np.where(b < 0, -1.0, 1.0)  # at b_k = 0 the odd flow's slope is s_k^2 dG_k/da_k
        active = np.flatnonzero(a > 0)
        dG = np.zeros((self.n, self.n))
        zero = np.setdiff1d(np.arange(self.n), active)
        if active.size == 1:
            (i,) = active
            dG[zero, zero] = 1 / (np.pi * a[i])  # (1/pi) int J0(a t) dt
        elif active.size == 2:
            i, j = active
            dG[np.ix_(active, active)] = sign_average_two_modes_jacobian(a[i], a[j])
            big, small = max(a[i], a[j]), min(a[i], a[j])
            dG[zero, zero] = 2 * special.ellipk((small / big) ** 2) / (np.pi**2 * big)
        else:
            dG = ba.sign_average(a, want_jac=True, jac_tol=tol)[1]
        coupling = self.forcing.eps * self._tip / self._omega
        return -np.diag(self.decay) + (coupling * s)[:, None] * dG * (s * speed)[None, :]

    def _heaviside_jacobian(self, A, tol):
        p = np.abs(A * self._tip)
        x0 = self.forcing.x0
        active = np.flatnonzero(p > 0)
        if active.size >= 2:
            P, dP = ba.heaviside_average(p, x0, want_jac=True, jac_tol=tol)
        else:
            P = heaviside_average(p, x0)
            dP = np.zeros((self.n, self.n))
            if active.size == 1:
                (i,) = active
                z = float(np.clip(x0 / p[i], -1.0, 1.0))
                dP[i, i] = -z * np.sqrt(1 - z * z) / (np.pi * p[i])  # eq. 18 differentiated
        diag = np.diag(self.decay * (-1 + self._gain * P))
        return diag + (self.decay * A * self._gain)[:, None] * dP * (np.sign(A) * self._tip)[None, :]

    # -- trajectories --------------------------------------------------------------
    def amplitude_scale(self) -> float:
        """Natural amplitude scale: the largest single-mode limit cycle amplitude
        (sign: ``4 eps Phi_nk/(beta pi omega_k^3)``), else ``|x0|/min Phi_nk``, else 1."""
        tip, omega, beta = self._tip, self._omega, self.chain.beta
        if isinstance(self.forcing, SignForcing):
            return float(np.max(4 * self.forcing.eps * tip / (beta * np.pi * omega**3)))
        return float(abs(self.forcing.x0) / np.min(tip)) or 1.0

    def integrate(self, A0, t_span, t_eval=None, rtol=1e-9, atol=None):
        """Integrate the slow flow from ``A0`` over ``t_span`` (scipy ``solve_ivp``, RK45).

        A trajectory whose amplitudes grow beyond :data:`DIVERGENCE_FACTOR` times the
        larger of ``|A0|`` and :meth:`amplitude_scale` (Heaviside ``q~ > 2``) stops there
        with ``success=False`` and a message saying so.
        """
        A0 = as_amplitudes(A0, self.n, "A0")
        if A0.ndim != 1:
            raise ValueError(f"`A0` must have shape ({self.n},), got {A0.shape}")
        t_span = as_time_span(t_span)
        t_eval = as_output_times(t_eval, t_span)
        rtol = as_scalar_in(rtol, "rtol", 0.0, 1.0)
        if atol is None:
            atol = 1e-12 * max(1.0, float(np.max(np.abs(A0))))
        atol = as_positive_scalar(atol, "atol")
        limit = DIVERGENCE_FACTOR * max(float(np.max(np.abs(A0))), self.amplitude_scale())

        def escaped(t, y):
            return limit - np.max(np.abs(y))

        escaped.terminal = True
        sol = integrate.solve_ivp(lambda t, y: self.rhs(y), t_span, A0, t_eval=t_eval,
                                  rtol=rtol, atol=atol, method="RK45", events=escaped)
        if sol.status == 1:
            t_stop = float(sol.t_events[0][0])
            return SlowFlowTrajectory(
                t=sol.t, A=sol.y, success=False,
                message=f"diverged: amplitudes exceeded {limit:.3g} at t = {t_stop:.6g}")
        return SlowFlowTrajectory(t=sol.t, A=sol.y, success=bool(sol.success), message=sol.message)
