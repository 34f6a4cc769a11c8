"""Critical points of the slow flow: modal limit cycles and mixed-mode saddles.

* Axial points (one mode active) have closed forms for any ``n``: eqs. 6-7 and
  Section 2.3.1 for sign forcing, eqs. 13-14 and eq. 18 for Heaviside forcing.
* Planar mixed-mode points of a mode pair solve ``F(delta) = 0`` (eq. 5); their
  out-of-plane eigenvalues follow eq. 9.
* :func:`find_critical_points` searches the bounded domain of eq. 11 numerically.
"""
from __future__ import annotations

from dataclasses import dataclass
import functools
import math

import numpy as np
from scipy import optimize, special

from .._util.results import Results
from .._util.validation import (ArgumentTypeError, as_int, as_mode_pair, as_positive_vector,
                                as_scalar_in, as_seed, snap_to_thresholds)
from ..model.checks import check_chain_forcing
from .axial import (HEAVISIDE_THRESHOLDS, SIGN_THRESHOLDS, axial_amplitudes, axial_eigenvalues,
                    code_from_eigenvalues)
from ..model.chain import Chain
from ..model.forcing import SignForcing
from .slowflow import SlowFlow, elliptic_b, rest_fraction, sign_average_two_modes

#: Accuracy of the Jacobians used for Newton steps in :func:`find_critical_points`.
NEWTON_JACOBIAN_TOL = 1e-6
#: Iterates of :func:`find_critical_points` with a component below this fraction of its
#: bound continue on the face without it.
SNAP_FRACTION = 1e-3
#: Greek letters of the paper's planar saddles in 3-DOF (Fig. 5), by mode pair.
PLANE_LETTERS = {(1, 2): "alpha", (1, 3): "beta", (2, 3): "gamma"}


@dataclass(frozen=True, eq=False)
class CriticalPoint:
    """A critical point of the slow flow (a frozen result: built complete, never changed).

    Attributes
    ----------
    amplitudes : ndarray (n,)
        Modal amplitudes ``A_i`` (non-negative representative of the symmetric copies).
    eigenvalues : ndarray (n,)
        Eigenvalues of the slow-flow Jacobian there (real for axial points).
    stable : bool
        All eigenvalues have negative real part.
    kind : str
        ``"node"`` (stable), ``"saddle"`` or ``"source"``.
    modes : tuple of int
        The 1-based modes with non-zero amplitude.
    out_of_plane_eigenvalues : ndarray or None
        For planar points: eigenvalues along the modes outside the plane (eq. 9).
    label : str or None
        For planar points: ``"alpha-"``, ``"beta+"``, ... in 3-DOF (Fig. 5); ``-`` is an
        attracting saddle (out-of-plane eigenvalues negative), ``+`` a repelling one.
    """

    amplitudes: np.ndarray
    eigenvalues: np.ndarray
    stable: bool
    kind: str
    modes: tuple
    out_of_plane_eigenvalues: np.ndarray | None = None
    label: str | None = None

    def as_row(self) -> dict:
        """One table row: modes, kind, stability, label, ``A1..`` and ``lambda1..`` (real parts)."""
        row = {"modes": self.modes, "kind": self.kind, "stable": self.stable, "label": self.label}
        row.update({f"A{i + 1}": a for i, a in enumerate(self.amplitudes)})
        row.update({f"lambda{i + 1}": np.real(e) for i, e in enumerate(self.eigenvalues)})
        return row


class CriticalPoints(Results):
    """An immutable sequence of :class:`CriticalPoint` with a table view.

    What :func:`axial_points`, :func:`mixed_points` and :func:`find_critical_points`
    return.  It behaves as a tuple; concatenating it with another sequence of points
    (``axial + mixed``, or a list) gives a :class:`CriticalPoints` again, and
    :meth:`to_frame` makes a table of any such collection, e.g.
    ``CriticalPoints(my_list).to_frame()``.

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.Chain([1, 0.05], [1, 0.79], beta=0.02)
    >>> pts = saf.axial_points(ch, saf.SignForcing(0.02)) + saf.mixed_points(ch, saf.SignForcing(0.02))
    >>> pts.to_frame()[["modes", "kind"]].values.tolist()
    [[(1,), 'node'], [(2,), 'node'], [(1, 2), 'saddle']]
    """

    __slots__ = ()

    def __new__(cls, points=()):
        points = tuple(points)
        if not all(isinstance(p, CriticalPoint) for p in points):
            raise TypeError("`points` must hold CriticalPoint objects")
        return super().__new__(cls, points)


def _classify(eigenvalues):
    re = np.real(eigenvalues)
    if np.all(re < 0):
        return True, "node"
    if np.all(re > 0):
        return False, "source"
    return False, "saddle"




def axial_points(chain: Chain, forcing) -> CriticalPoints:
    """One :class:`CriticalPoint` per mode that has a single-mode limit cycle.

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.Chain([1, 0.05], [1, 0.79], beta=0.02)
    >>> [p.kind for p in saf.axial_points(ch, saf.SignForcing(0.02))]
    ['node', 'node']
    """
    amplitudes = axial_amplitudes(chain, forcing)
    eigen = axial_eigenvalues(chain, forcing)
    points = []
    for k in range(chain.n):
        if not np.isfinite(amplitudes[k]):
            continue
        A = np.zeros(chain.n)
        A[k] = amplitudes[k]
        stable, kind = _classify(eigen[k])
        points.append(CriticalPoint(A, eigen[k].copy(), stable, kind, (k + 1,)))
    return CriticalPoints(points)


def axial_stability(chain: Chain, forcing) -> np.ndarray:
    """Boolean per mode: its single-mode limit cycle exists and is stable (Tables 1, 3)."""
    return np.array([c == "S" for c in code_from_eigenvalues(axial_eigenvalues(chain, forcing))])


def trivial_point(chain: Chain, forcing) -> CriticalPoint:
    """The equilibrium ``A = 0``.

    Under sign forcing it is always unstable (the slow flow is not differentiable
    there; every amplitude grows at rate ``2 eps Phi_ni/(pi omega_i)``): eigenvalues
    are reported as ``+inf``.  Under Heaviside forcing with ``x0 > 0`` it is stable iff
    all ``q~_i < 1`` (Table 4); with ``x0 < 0`` always stable.
    """
    check_chain_forcing(chain, forcing)
    n = chain.n
    if isinstance(forcing, SignForcing):
        eig = np.full(n, np.inf)
    else:
        q_tilde = snap_to_thresholds(chain.q_tilde(forcing.eps), HEAVISIDE_THRESHOLDS)
        eig = chain.decay_rates * (-1 + q_tilde * rest_fraction(forcing.x0))
    stable, kind = _classify(eig)
    return CriticalPoint(np.zeros(n), eig, stable, kind, ())


def amplitude_bounds(chain: Chain, forcing) -> np.ndarray:
    """Upper bounds ``L_k`` on every critical point's amplitudes (eq. 11, Appendix A).

    At a critical point ``sum_i omega_i^4 A_i (A_i - A_i*) <= 0``, an ellipsoid; its
    extent along mode ``k`` gives ``L_k = (A_k*/2)(1 + sqrt(sum_i q_ki))`` for any ``n``
    (for ``n = 3, k = 1`` this is eq. 11's ``L_1``).  Derived for sign forcing only.

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.Chain([1.0], [1.0], beta=0.02)
    >>> bool(np.isclose(saf.amplitude_bounds(ch, saf.SignForcing(0.02))[0], 4 / np.pi))
    True
    """
    check_chain_forcing(chain, forcing)
    if not isinstance(forcing, SignForcing):
        raise ValueError("`forcing`: the bounds of eq. 11 are derived for SignForcing only")
    a_star = axial_amplitudes(chain, forcing)
    return a_star / 2 * (1 + np.sqrt(chain.q_matrix.sum(axis=1)))


# ---------------------------------------------------------------------------
# Planar mixed-mode points (sign forcing)
# ---------------------------------------------------------------------------

def saddle_function(delta, q):
    """``F(delta)`` of eq. 5, whose positive root locates the 2-DOF mixed-mode saddle.

    ``F = (delta^2/q - 1) E(delta^2) + (1 - delta^2) K(delta^2)`` for ``delta < 1`` and
    ``F = (1 - q/delta^2) E(delta^-2) - (1 - delta^-2) K(delta^-2)`` for ``delta > 1``.
    ``F`` jumps at ``delta = 1`` (from ``1/q - 1`` to ``1 - q``); NaN is returned there.

    Examples
    --------
    >>> float(saddle_function(mixed_mode_ratio(0.75), 0.75)) == 0.0 or abs(float(saddle_function(mixed_mode_ratio(0.75), 0.75))) < 1e-12
    True
    """
    d = np.asarray(delta, dtype=float)
    q = float(q)
    if not np.isfinite(q) or q <= 0:
        raise ValueError(f"`q` must be positive and finite, got {q!r}")
    if np.any(~np.isfinite(d) | (d < 0)):
        raise ValueError("`delta` must be non-negative and finite")
    with np.errstate(divide="ignore", invalid="ignore"):
        m_lo = np.where(d < 1, d * d, 0.0)
        m_hi = np.where(d > 1, 1 / np.where(d > 1, d * d, 1.0), 0.0)
        below = (m_lo / q - 1) * special.ellipe(m_lo) + (1 - m_lo) * special.ellipk(m_lo)
        above = (1 - q * m_hi) * special.ellipe(m_hi) - (1 - m_hi) * special.ellipk(m_hi)
    return np.where(d < 1, below, np.where(d > 1, above, np.nan))


def mixed_mode_ratio(q: float) -> float:
    """Root ``delta`` of ``F(delta) = 0`` (eq. 5) for a pair with ratio ``q``; NaN outside (0.5, 2).

    With ``m = delta^2`` (``delta < 1``) the balance reads ``E(m) = q B(m)``, and with
    ``m = delta^-2`` (``delta > 1``) it reads ``B(m) = q E(m)``, where
    ``B(m) = (E(m) - (1-m)K(m))/m``; ``E/B`` falls from 2 to 1 on ``0 <= m <= 1``.

    Examples
    --------
    >>> mixed_mode_ratio(1.0)
    1.0
    >>> bool(np.isnan(mixed_mode_ratio(2.5)))
    True
    """
    return _mixed_mode_ratio(float(snap_to_thresholds(q, SIGN_THRESHOLDS)))


@functools.lru_cache(maxsize=4096)
def _mixed_mode_ratio(q: float) -> float:
    # remembered: a stability map asks for the same q_12 = q1 and q_13 = q2 on every row
    # and column, and each is a root solve
    if not 0.5 < q < 2:
        return np.nan
    if q == 1:
        return 1.0
    if q > 1:
        m = optimize.brentq(lambda m: special.ellipe(m) - q * elliptic_b(m), 0.0, 1.0, xtol=1e-15, rtol=1e-15)
        return float(np.sqrt(m))
    m = optimize.brentq(lambda m: elliptic_b(m) - q * special.ellipe(m), 0.0, 1.0, xtol=1e-15, rtol=1e-15)
    return float(1 / np.sqrt(m))


def planar_saddle_eigenvalue_ratio(q_matrix, pair, mode):
    """Out-of-plane eigenvalue of the planar saddle of ``pair`` along ``mode``, in units of
    ``beta omega_l^2/2`` (eq. 9 in q-form); NaN if the saddle does not exist.

    With ``delta`` from :func:`mixed_mode_ratio`, the larger tip-velocity contribution
    ``h`` (``h = i`` if ``delta < 1``) and ``m = min(delta, 1/delta)^2``, the value is
    ``-1 + q_hl K(m) / (2 E(m))``; its limits give eq. 10.  ``q_matrix`` may carry
    trailing axes (a grid of q matrices, shape ``(n, n, ...)``); the result then has them.

    Examples
    --------
    >>> from saf_core.model.chain import q_matrix_from_ratios
    >>> q = q_matrix_from_ratios([1.14, 1.19])    # the point of Fig. 6(c)
    >>> round(planar_saddle_eigenvalue_ratio(q, (1, 2), 3), 4)
    0.4871
    """
    q_matrix = np.asarray(q_matrix, dtype=float)
    i, j = (int(p) - 1 for p in pair)
    l = int(mode) - 1
    delta = np.vectorize(mixed_mode_ratio, otypes=[float])(q_matrix[i, j])
    lower = delta <= 1
    m = np.where(lower, delta**2, delta**-2.0)
    q_hl = np.where(lower, q_matrix[i, l], q_matrix[j, l])
    with np.errstate(invalid="ignore"):
        ratio = -1 + q_hl * special.ellipk(m) / (2 * special.ellipe(m))
    return float(ratio) if ratio.ndim == 0 else ratio


def out_of_plane_eigenvalue(chain: Chain, forcing: SignForcing, amplitudes, mode: int) -> float:
    """Eigenvalue along an inactive ``mode`` (1-based) at a two-mode point (eq. 9).

    ``lambda = -beta omega_l^2/2 + 2 eps Phi_nl^2 K(m) / (pi^2 a_max)`` where
    ``a = Phi_n omega A`` over the two active modes and ``m = (a_min/a_max)^2``: the
    density at zero of the two-mode tip velocity sets the rate.
    """
    a = np.abs(np.asarray(amplitudes, float) * chain.tip * chain.omega)
    active = a[a > 0]
    a_max, a_min = active.max(), active.min()
    l = mode - 1
    return float(-chain.decay_rates[l]
                 + 2 * forcing.eps * chain.tip[l] ** 2 * special.ellipk((a_min / a_max) ** 2) / (np.pi**2 * a_max))


def mixed_points(chain: Chain, forcing, modes=(1, 2)) -> CriticalPoints:
    """Planar mixed-mode critical points with exactly the two ``modes`` active.

    Sign forcing: at most one point (per quadrant) from eq. 5, existing iff
    ``0.5 < q_ij < 2`` (Table 2); it is always a saddle in its plane.  Heaviside forcing:
    found numerically from the two-mode balance (no closed form exists, Section 3.1).

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.Chain([1, 0.05], [1, 0.79], beta=0.02)
    >>> [p.kind for p in saf.mixed_points(ch, saf.SignForcing(0.02), modes=(1, 2))]
    ['saddle']
    """
    check_chain_forcing(chain, forcing)
    i, j = sorted(as_mode_pair(modes, chain.n))
    sf = SlowFlow(chain, forcing)
    if isinstance(forcing, SignForcing):
        delta = mixed_mode_ratio(chain.q_matrix[i - 1, j - 1])
        if np.isnan(delta):
            return CriticalPoints()
        g_i, g_j = sign_average_two_modes(1.0, delta)
        coupling = forcing.eps * chain.tip / chain.omega
        A = np.zeros(chain.n)
        A[i - 1] = coupling[i - 1] * g_i / chain.decay_rates[i - 1]
        A[j - 1] = coupling[j - 1] * g_j / chain.decay_rates[j - 1]
        candidates = [A]
    else:
        candidates = _heaviside_planar_candidates(sf, i - 1, j - 1)
    return CriticalPoints(_make_point(sf, A) for A in candidates)


def _heaviside_planar_candidates(sf: SlowFlow, i: int, j: int):
    """Roots of the slow flow in the plane of modes ``i, j`` (0-based) with both active.

    ``hybr`` from a 6 x 6 grid of starts.  The iterations evaluate the flow on the plane
    directly (:meth:`SlowFlow.plane_rhs`: the nested quadrature, the path ``sf.rhs``
    takes there except near an axis, at a fraction of the cost); a root is accepted on
    ``sf.rhs`` itself.
    """
    scale = np.nanmax(np.r_[axial_amplitudes(sf.chain, sf.forcing), abs(sf.forcing.x0) / sf.chain.tip])
    rates = sf.chain.decay_rates[[i, j]]

    def in_plane(x):
        A = np.zeros(sf.n)
        A[[i, j]] = x
        return A

    def search_rhs(x):
        if not np.all(np.isfinite(x)):  # hybr can step to NaN from a flat region
            return np.full(2, np.nan)
        return sf.plane_rhs(x, i, j) / rates

    def plane_rhs(x):
        return sf.rhs(in_plane(x))[[i, j]] / rates

    found = []
    grid = np.linspace(0.05, 1.5, 6) * scale
    for a in grid:
        for b in grid:
            sol = optimize.root(search_rhs, [a, b], method="hybr", options={"xtol": 1e-12})
            x = np.abs(sol.x)
            if sol.success and np.all(x > 1e-6 * scale) and np.max(np.abs(plane_rhs(x))) < 1e-9:
                if not any(np.allclose(x, y, rtol=1e-6) for y in found):
                    found.append(x)
    return [in_plane(x) for x in found]


def _tangent_pair_eigenvalues(sf: SlowFlow, A: np.ndarray, J: np.ndarray) -> np.ndarray:
    """Eigenvalues where two active modes' tip contributions are equal (sign forcing).

    At ``a_i = a_j`` (``q_ij = 1`` in eq. 5, ``delta = 1``) the averages of eqs. 3-4 have a
    logarithmic singularity (``K(1)``), so the Jacobian has infinite entries and its
    eigenvalues are limits.  The averages are homogeneous of degree 0 in the amplitudes,
    so the radial direction ``v = A`` is finite, ``J v = -zeta * v``, and the singular part
    has rank one: ``K (c_i, -c_j)^T (-s_i, s_j)`` with ``c = eps Phi_n / omega`` and
    ``s = Phi_n omega`` (the symmetry of the second derivatives of ``E|X|`` fixes the
    relative weights).  Its eigenvalue diverges with the sign of the infinite diagonal;
    the other tends to ``w^T J v / w^T v`` with ``w = (1/c_i, 1/c_j)``, the left null
    vector of the singular part.  Inactive modes keep their (eq. 9) diagonal entries.
    """
    active = np.flatnonzero(A != 0)
    a = np.abs(A * sf.chain.tip * sf.chain.omega)
    if not (isinstance(sf.forcing, SignForcing) and active.size == 2
            and abs(a[active[0]] / a[active[1]] - 1) < 1e-9):
        raise ValueError(
            f"the slow flow is not differentiable at the amplitudes {A.tolist()} (tangent modal "
            "contributions), so their eigenvalues are not defined")
    inactive = np.flatnonzero(A == 0)
    zeta = sf.chain.decay_rates[active]
    c = (sf.forcing.eps * sf.chain.tip / sf.chain.omega)[active]
    v, w = A[active], 1.0 / c
    finite = -float(w @ (zeta * v)) / float(w @ v)
    diverging = math.copysign(math.inf, float(np.sum(np.sign(np.diag(J)[active]))))
    return np.r_[np.diag(J)[inactive], finite, diverging]


def _make_point(sf: SlowFlow, A) -> CriticalPoint:
    A = np.asarray(A, dtype=float)
    J = sf.jacobian(A)
    eig = np.linalg.eigvals(J) if np.all(np.isfinite(J)) else _tangent_pair_eigenvalues(sf, A, J)
    eig = eig[np.argsort(np.real(eig))]
    stable, kind = _classify(eig)
    active = tuple(int(k) + 1 for k in np.flatnonzero(A != 0))
    out, label = None, None
    if len(active) == 2 and sf.n > 2:
        inactive = [k for k in range(sf.n) if A[k] == 0]
        if isinstance(sf.forcing, SignForcing):
            out = np.array([out_of_plane_eigenvalue(sf.chain, sf.forcing, A, k + 1) for k in inactive])
        else:
            out = np.real(np.diag(J)[inactive])
        sign = "-" if np.all(out < 0) else "+"
        letter = PLANE_LETTERS.get(active) if sf.n == 3 else None
        label = f"{letter}{sign}" if letter else f"P{active[0]}{active[1]}{sign}"
    return CriticalPoint(A, eig, stable, kind, active, out_of_plane_eigenvalues=out, label=label)


# ---------------------------------------------------------------------------
# Numerical search of the bounded domain (eq. 11)
# ---------------------------------------------------------------------------

#: Largest number of random starts :func:`find_critical_points` accepts.
MAX_STARTS = 100_000


def _last_value(fn):
    """Remember ``fn``'s last argument and result: scipy's ``hybr`` evaluates the function
    and the Jacobian at the start once to check their shapes, then again to begin."""
    last = {}

    def wrapper(x):
        key = np.asarray(x, dtype=float).tobytes()
        if last.get("key") != key:
            last["key"], last["value"] = key, fn(x)
        return last["value"].copy()

    return wrapper


class _LeftFace(Exception):
    """An iterate came within the snap distance of a smaller face."""

    def __init__(self, A):
        super().__init__()
        self.A = A


def _solve_on_faces(sf: SlowFlow, A0, rates, snap):
    """Newton-type solve (``hybr``) from ``A0`` within its face of the amplitude space.

    Every coordinate face is invariant (the flow is odd in each ``A_k`` and its Jacobian
    block-diagonal there), so a start on a face is solved on it alone.  An iterate whose
    component falls below ``snap`` is heading for a smaller face: the solve restarts
    there (such iterates would make the Bessel integrals long, ~1/ratio).  Returns the
    final amplitudes, or None when the non-differentiable origin is reached.
    """
    n = A0.size
    A0 = np.asarray(A0, dtype=float)
    while True:
        face = np.flatnonzero(A0 != 0)
        if face.size == 0:
            return None

        def on_face(x, face=face):
            A = np.zeros(n)
            A[face] = x
            return A

        @_last_value
        def face_rhs(x, face=face):
            A = on_face(x)
            near = (A != 0) & (np.abs(A) < snap)
            if np.any(near) and not np.all(near | (A == 0)):
                raise _LeftFace(np.where(near, 0.0, A))
            return sf.rhs(A)[face] / rates[face]

        @_last_value
        def face_jac(x, face=face):
            # Newton steps need few digits; the points' eigenvalues use the default tol
            return sf.jacobian(on_face(x), tol=NEWTON_JACOBIAN_TOL)[np.ix_(face, face)] / rates[face, None]

        try:
            sol = optimize.root(face_rhs, A0[face], jac=face_jac, method="hybr", options={"xtol": 1e-13})
        except _LeftFace as left:
            A0 = left.A
            continue
        except ValueError:  # reached the non-differentiable origin
            return None
        return on_face(sol.x)


def find_critical_points(sf: SlowFlow, n_starts: int = 60, seed: int = 0, bounds=None,
                         tol: float = 1e-10) -> CriticalPoints:
    """Multi-start root finding for every critical point in the non-negative orthant.

    Starts are drawn uniformly in the box ``[0, L]`` (``L`` from eq. 11 for sign forcing,
    or ``bounds``) plus every axis, plane and corner of it; each Newton-type solve
    (``scipy.optimize.root``, analytic Jacobian) that converges is kept once
    (deduplicated in relative amplitude).  The trivial point is not reported.
    Starts on a face of the box are solved within that face, which the flow leaves
    invariant; an iterate that comes within ``SNAP_FRACTION`` of a smaller face
    continues on it.

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.Chain([1, 0.05], [1, 0.79], beta=0.02)
    >>> pts = saf.find_critical_points(saf.SlowFlow(ch, saf.SignForcing(0.02)), n_starts=10)
    >>> sorted(p.modes for p in pts)
    [(1,), (1, 2), (2,)]
    """
    if not isinstance(sf, SlowFlow):
        raise ArgumentTypeError(f"`sf` must be a SlowFlow, got {type(sf).__name__}")
    n_starts = as_int(n_starts, "n_starts", minimum=1, maximum=MAX_STARTS)
    seed = as_seed(seed)
    tol = as_scalar_in(tol, "tol", 0.0, 1e-2, closed="right")  # a residual, scaled to 1
    n = sf.n
    if bounds is None:
        if isinstance(sf.forcing, SignForcing):
            bounds = amplitude_bounds(sf.chain, sf.forcing)
        else:
            a_star = axial_amplitudes(sf.chain, sf.forcing)
            scale = np.nanmax(np.r_[a_star, 10 * abs(sf.forcing.x0) / sf.chain.tip.min()])
            bounds = np.full(n, 2 * scale)
    else:
        bounds = as_positive_vector(bounds, "bounds", length=n)
    bounds = np.asarray(bounds, dtype=float)
    if bounds.shape != (n,) or not np.all(np.isfinite(bounds)) or np.any(bounds <= 0):
        raise ValueError(f"`bounds` must be {n} positive finite numbers")
    rng = np.random.default_rng(seed)
    starts = [rng.uniform(0.05, 1.0, n) * bounds for _ in range(int(n_starts))]
    for mask in range(1, 2**n):  # every face of the box, scaled to its middle
        sel = np.array([(mask >> k) & 1 for k in range(n)], bool)
        for frac in (0.3, 0.7):
            starts.append(np.where(sel, frac * bounds, 0.0))
    rates = sf.decay * bounds

    def scaled(A):
        return sf.rhs(A) / rates

    found = []
    for A0 in starts:
        A = _solve_on_faces(sf, A0, rates, SNAP_FRACTION * bounds)
        if A is None:
            continue
        A = np.abs(A)
        A[A < 1e-9 * bounds] = 0.0
        if not np.any(A > 0) or np.any(A > 1.5 * bounds):
            continue
        if np.max(np.abs(scaled(A))) > tol:
            continue
        if any(np.allclose(A, B, rtol=1e-6, atol=1e-8 * bounds.max()) for B in found):
            continue
        found.append(A)
    points = [_make_point(sf, A) for A in found]
    return CriticalPoints(sorted(points, key=lambda p: (len(p.modes), p.modes)))
