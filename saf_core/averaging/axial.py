"""Single-mode limit cycles: amplitudes and axial eigenvalues in closed form.

The closed forms of eqs. 6-7 (sign forcing, Section 2.3.1 for ``n`` modes) and of eqs.
13, 14, 18 (Heaviside forcing) for the axial critical points ``A = A_k* e_k``.  They live
below :mod:`saf_core.averaging.critical` and :mod:`saf_core.resonance`, which both build on them.
"""
from __future__ import annotations

import functools

import numpy as np
from scipy import optimize

from ..model.checks import check_chain_forcing as _check
from .._util.validation import snap_to_thresholds
from ..model.chain import Chain
from ..model.forcing import SignForcing, sign_cycle_amplitudes

#: Thresholds of the sign-forcing ratios ``q_ij`` (Tables 1-2): a ratio within a few
#: ulps of one counts as on it, and on it the strict inequalities fail (see
#: :mod:`saf_core._util.validation`).
SIGN_THRESHOLDS = (0.5, 1.0, 2.0)

#: Thresholds of the Heaviside ratios ``q~`` (Tables 3-4).
HEAVISIDE_THRESHOLDS = (1.0, 2.0)


# ---------------------------------------------------------------------------
# Heaviside single-mode balance (eq. 18)
# ---------------------------------------------------------------------------

def heaviside_gain(delta_hat):
    """``f_8(delta) = pi - arccos(delta) + delta*sqrt(1 - delta^2)`` of eq. 18, clipped to [-1, 1]."""
    d = np.clip(delta_hat, -1.0, 1.0)
    return np.pi - np.arccos(d) + d * np.sqrt(1 - d * d)


def heaviside_sdof_rhs(A, *, omega, beta, q_tilde, x0):
    """Right-hand side ``f~(A)`` of eq. 18 for one mode (tip participation absorbed in ``A``).

    Examples
    --------
    >>> float(heaviside_sdof_rhs(0.01, omega=1.0, beta=0.02, q_tilde=1.5, x0=0.03))
    5e-05
    """
    A = np.asarray(A, dtype=float)
    safe = np.where(A > 0, A, 1.0)
    gain = np.where(A > abs(x0), heaviside_gain(x0 / safe) / np.pi, 1.0 if x0 > 0 else 0.0)
    return beta * omega**2 * A / 2 * (-1 + q_tilde * gain)


def heaviside_delta_hat(q_tilde, x0):
    """Root ``delta^ = x0/(Phi A*)`` of the single-mode balance ``q~ f_8(delta^)/pi = 1``.

    Returns NaN when no limit cycle exists: for ``x0 > 0`` one exists iff
    ``1 < q~ < 2`` (stable, Table 4); for ``x0 < 0`` an unstable one exists iff ``q~ > 2``.
    A ``q~`` within a few ulps of 1 or 2 counts as on the threshold (no cycle; see
    :mod:`saf_core._util.validation`).
    """
    q_tilde = float(snap_to_thresholds(q_tilde, HEAVISIDE_THRESHOLDS))
    return _heaviside_delta_hat(q_tilde, int(np.sign(x0)))


@functools.lru_cache(maxsize=4096)
def _heaviside_delta_hat(q_tilde: float, x0_sign: int) -> float:
    # remembered: only the sign of x0 matters, and a stability map asks for the same
    # q~ on every row and column
    target = np.pi / q_tilde
    if x0_sign > 0 and 1 < q_tilde < 2:
        lo, hi = 0.0, 1.0
    elif x0_sign < 0 and q_tilde > 2:
        lo, hi = -1.0, 0.0
    else:
        return np.nan
    return optimize.brentq(lambda d: heaviside_gain(d) - target, lo, hi, xtol=1e-15, rtol=1e-15)


# ---------------------------------------------------------------------------
# Axial points
# ---------------------------------------------------------------------------

def axial_amplitudes(chain: Chain, forcing) -> np.ndarray:
    """Single-mode limit-cycle amplitudes ``A_k*`` (NaN where mode ``k`` has none).

    Sign forcing: ``A_k* = 4 eps Phi_nk / (beta pi omega_k^3)`` (eqs. 6-7).
    Heaviside forcing: ``A_k* = x0 / (Phi_nk delta^_k)`` with ``delta^_k`` the root of eq. 18.

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.Chain([1.0], [1.0], beta=0.02)
    >>> bool(np.isclose(axial_amplitudes(ch, saf.SignForcing(0.02))[0], 4 / np.pi, rtol=1e-14))
    True
    """
    _check(chain, forcing)
    tip = chain.tip
    if isinstance(forcing, SignForcing):
        return sign_cycle_amplitudes(chain, forcing.eps)
    q_tilde = chain.q_tilde(forcing.eps)
    delta = np.array([heaviside_delta_hat(q, forcing.x0) for q in q_tilde])
    return forcing.x0 / (tip * delta)


def sign_axial_eigenvalue_ratios(q_matrix) -> np.ndarray:
    """Axial eigenvalues under sign forcing in units of the decay rates ``beta omega_j^2/2``.

    Row ``k``: ``-1`` along mode ``k`` and ``-(2 - q_kj)/2`` along mode ``j`` (eqs. 6-7),
    so mode ``k``'s cycle is stable iff ``q_kj < 2`` for every ``j != k`` (Table 1).
    """
    q_matrix = snap_to_thresholds(q_matrix, SIGN_THRESHOLDS)
    ratios = -(2 - q_matrix) / 2
    ratios[np.diag_indices(q_matrix.shape[0])] = -1.0
    return ratios


def heaviside_axial_eigenvalue_ratios(q_tilde, x0_sign: float = 1.0) -> np.ndarray:
    """Axial eigenvalues under Heaviside forcing in units of ``beta omega_j^2/2`` (eqs. 13-14).

    Row ``k`` (NaN if mode ``k`` has no cycle): ``-(1 - q~_j arccos(-delta^_k)/pi)``
    along ``j != k`` and ``-2 q~_k delta^_k sqrt(1 - delta^_k^2)/pi`` along ``k``.  Only the
    sign of ``x0`` matters: ``delta^_k`` depends on ``q~_k`` alone.
    """
    q_tilde = np.asarray(q_tilde, dtype=float)
    n = q_tilde.size
    ratios = np.full((n, n), np.nan)
    for k in range(n):
        d = heaviside_delta_hat(q_tilde[k], x0_sign)
        if np.isnan(d):
            continue
        ratios[k] = -(1 - q_tilde * np.arccos(-d) / np.pi)
        ratios[k, k] = -2 * q_tilde[k] / np.pi * d * np.sqrt(1 - d * d)
    return ratios


def stable_modes(rows) -> np.ndarray:
    """Whether each mode's cycle is stable, from axial eigenvalue rows (shape ``(n, n,
    ...)``, trailing axes for a grid of chains): every eigenvalue of its row finite and
    negative (a NaN row: no cycle)."""
    rows = np.asarray(rows, dtype=float)
    return np.all(np.isfinite(rows) & (rows < 0), axis=1)


def code_from_eigenvalues(rows) -> str:
    """``S``/``U`` per mode from a matrix of axial eigenvalue rows -- absolute, or as ratios
    to the decay rates, only their signs matter (NaN row: no cycle)."""
    return "".join("S" if stable else "U" for stable in stable_modes(rows))


def axial_eigenvalues(chain: Chain, forcing) -> np.ndarray:
    """Eigenvalues at each axial point: row ``k`` holds the ``n`` eigenvalues at mode ``k``'s cycle.

    Sign forcing: ``-beta omega_k^2/2`` along mode ``k`` and ``-(beta omega_j^2/4)(2 - q_kj)``
    along mode ``j`` (eqs. 6-7, Section 2.3.1).  Heaviside: eqs. 13-14 generalised,
    ``-(beta omega_j^2/2)(1 - q~_j arccos(-delta^_k)/pi)`` along ``j`` and
    ``-(beta omega_k^2 q~_k/pi) delta^_k sqrt(1 - delta^_k^2)`` along ``k``.  NaN rows for
    modes without a cycle.
    """
    _check(chain, forcing)
    if isinstance(forcing, SignForcing):
        ratios = sign_axial_eigenvalue_ratios(chain.q_matrix)
    else:
        ratios = heaviside_axial_eigenvalue_ratios(chain.q_tilde(forcing.eps), np.sign(forcing.x0))
    return ratios * chain.decay_rates[None, :]
