"""Compiled modal data of the design search (kept apart so that numba's on-disk cache
survives edits of :mod:`saf_core.design`).

The search and the polish of a design evaluate the modal data of trial chains a few
thousand times per design; with numpy and scipy each evaluation cost about 220 us, most
of it call overhead at these small sizes.  Compiled it costs a few microseconds.
"""
from __future__ import annotations

import numpy as np
from numba import njit


# numpy error model: an overflowing trial point gives inf/nan (as numpy would), which
# the search and the polish reject, instead of raising ZeroDivisionError
@njit(cache=True, error_model="numpy")
def modal_log_derivatives(log_params):
    """Eigenvalues, tip entries and their log-derivatives for ``[log m, log k]``.

    Returns ``lam`` (n,), ``tip`` (n,), and ``D`` of shape (2n, 2n): the Jacobian of
    ``[log lam; log tip]`` with respect to ``[log m_1..m_n, log k_1..k_n]``, from the
    standard first-order perturbation formulas of the symmetric pencil ``(K, M)`` with
    mass-normalised modes signed so that the tip entry is positive (as
    :func:`saf_core.model.modal.modal_decomposition`).
    """
    n = log_params.size // 2
    m = np.exp(log_params[:n])
    k = np.exp(log_params[n:])
    for j in range(n):
        if not (0.0 < m[j] < np.inf and 0.0 < k[j] < np.inf):
            # as scipy's eigh refuses such a pencil: the caller treats the point as failed
            raise ValueError("a trial mass or stiffness is zero or infinite")
    # the pencil (K, M) with diagonal M as the symmetric tridiagonal M^-1/2 K M^-1/2
    s = 1.0 / np.sqrt(m)
    S = np.zeros((n, n))
    for j in range(n):
        diag = k[j]
        if j + 1 < n:
            diag += k[j + 1]
            S[j, j + 1] = S[j + 1, j] = -k[j + 1] * s[j] * s[j + 1]
        S[j, j] = diag * s[j] * s[j]
    lam, V = np.linalg.eigh(S)
    phi = np.empty((n, n))
    for a in range(n):
        sign = 1.0 if V[n - 1, a] >= 0.0 else -1.0
        for p in range(n):
            phi[p, a] = sign * s[p] * V[p, a]
    tip = phi[n - 1].copy()
    # elongation of spring p in mode a (spring 1 is tied to the ground)
    stretch = phi.copy()
    for p in range(1, n):
        for a in range(n):
            stretch[p, a] = phi[p, a] - phi[p - 1, a]
    D = np.zeros((2 * n, 2 * n))
    for p in range(n):
        for i in range(n):
            # mass m_p: phi_a^T (dK - lam_i dM) phi_i = -lam_i m_p phi_pa phi_pi
            dlam_m = -lam[i] * m[p] * phi[p, i] * phi[p, i]
            dlam_k = k[p] * stretch[p, i] * stretch[p, i]
            dtip_m = -0.5 * tip[i] * m[p] * phi[p, i] * phi[p, i]
            dtip_k = 0.0
            for a in range(n):
                if a == i:
                    continue
                gap = lam[i] - lam[a]
                dtip_m += tip[a] * (-lam[i] * m[p] * phi[p, a] * phi[p, i]) / gap
                dtip_k += tip[a] * (k[p] * stretch[p, a] * stretch[p, i]) / gap
            D[i, p] = dlam_m / lam[i]
            D[i, n + p] = dlam_k / lam[i]
            D[n + i, p] = dtip_m / tip[i]
            D[n + i, n + p] = dtip_k / tip[i]
    return lam, tip, D
