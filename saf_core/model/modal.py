"""Modal data of the fixed-free chain from bare arrays, below both :mod:`saf_core.model.chain`
and :mod:`saf_core.design` (whose search needs it without building a chain).

The mode-sign convention is written here once: modes are mass-normalised with a
positive tip entry ``Phi[n-1, i] > 0``.
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

def stiffness_matrix(stiffnesses: np.ndarray) -> np.ndarray:
    """Tridiagonal stiffness matrix of the fixed-free chain (eq. 1)."""
    k = np.asarray(stiffnesses, dtype=float)
    n = k.size
    K = np.zeros((n, n))
    for j in range(n):
        K[j, j] += k[j]
        if j + 1 < n:
            K[j, j] += k[j + 1]
            K[j, j + 1] = K[j + 1, j] = -k[j + 1]
    return K


def modal_decomposition(masses: np.ndarray, stiffnesses: np.ndarray):
    """Squared natural frequencies (ascending) and mass-normalised modes ``Phi`` of eq. (1),
    each mode signed so that its tip entry ``Phi[n-1, i]`` is positive."""
    w2, phi = scipy.linalg.eigh(stiffness_matrix(stiffnesses), np.diag(masses))
    return w2, phi * np.where(phi[-1] < 0, -1.0, 1.0)
