"""A high-precision solution of the sign-forced chain: the reference of the accuracy rows.

Between two switches the chain is the linear system ``X' = A X + b s`` with
``X = (x, v)``, ``A = [[0, I], [-M^-1 K, -M^-1 C]]``, ``b = (0, eps e_n / m_n)`` and
``s = sign(v_n)`` held fixed, so ``X(t) = X_eq + V exp(Lambda t) V^-1 (X(0) - X_eq)``
with the eigen-decomposition ``A = V Lambda V^-1`` of the first-order matrix (not the
modal decomposition the simulator uses) and ``X_eq = -A^-1 b s`` (a static deflection,
zero velocity).  Everything is computed with mpmath at ``DIGITS`` significant digits:
the eigen-decomposition, the segment flows, and each switch time, bracketed by a scan of
``v_n`` at a sixteenth of the shortest period and then root-solved to full precision.
"""
from __future__ import annotations

import mpmath as mp
import numpy as np

DIGITS = 40
#: Scan step of the switch search, as a fraction of the shortest modal period.
SCAN_FRACTION = 1 / 16


def exact_sign_run(chain, eps: float, X0, t_end: float, digits: int = DIGITS):
    """Final state (float array ``(x, v)``) and switch count of the sign-forced chain
    from ``X0`` over ``(0, t_end)``, computed at ``digits`` significant digits."""
    with mp.workdps(digits):
        n = chain.n
        m = [mp.mpf(float(v)) for v in chain.masses]
        K = mp.matrix(chain.K.tolist())
        beta = mp.mpf(float(chain.beta))
        A = mp.zeros(2 * n, 2 * n)
        for i in range(n):
            A[i, n + i] = 1
            for j in range(n):
                A[n + i, j] = -K[i, j] / m[i]
                A[n + i, n + j] = -beta * K[i, j] / m[i]
        b = mp.zeros(2 * n, 1)
        b[2 * n - 1] = mp.mpf(float(eps)) / m[n - 1]
        lam, V = mp.eig(A)
        Vinv = mp.inverse(V)
        x_eq_unit = -(mp.inverse(A) * b)          # X_eq for s = +1
        h = SCAN_FRACTION * 2 * mp.pi / max(abs(mp.im(z)) for z in lam)
        X = mp.matrix([mp.mpf(float(v)) for v in X0])
        t, T = mp.mpf(0), mp.mpf(float(t_end))
        s = 1 if X[2 * n - 1] > 0 else -1
        switches = 0
        while True:
            c = Vinv * (X - s * x_eq_unit)
            w = [V[2 * n - 1, k] * c[k] for k in range(2 * n)]

            def tip_velocity(tau):
                return mp.re(mp.fsum(w[k] * mp.exp(lam[k] * tau) for k in range(2 * n)))

            left, root = mp.mpf(0), None
            while t + left < T:
                right = min(left + h, T - t)
                if s * tip_velocity(right) < 0:
                    lo = left if left > 0 else right * mp.mpf("1e-30")
                    root = mp.findroot(tip_velocity, (lo, right), solver="anderson")
                    break
                left = right
            tau = T - t if root is None else root
            X = s * x_eq_unit + V * mp.matrix([c[k] * mp.exp(lam[k] * tau)
                                               for k in range(2 * n)])
            X = mp.matrix([mp.re(v) for v in X])
            if root is None:
                return np.array([float(v) for v in X]), switches
            t += root
            X[2 * n - 1] = mp.mpf(0)
            s, switches = -s, switches + 1
