"""The chain under a discontinuous tip force as a switched *linear* system.

Both forcings of the paper make eq. (1) piecewise linear: the state ``X = [x, v]``
obeys ``Xdot = A_r X + b_r`` in region ``r`` of a switching surface ``g(X) = 0`` with
``g = gvec.X + gconst`` (region 1 where ``g > 0``, region 0 where ``g < 0``):

* sign forcing: ``g = v_n``; the regions share ``A`` and differ by the constant
  force ``+-eps`` on the tip mass (``b_1 = -b_0``);
* Heaviside forcing: ``g = x_n + x0``; region 1 has the damping matrix
  ``C - eps e_n e_n^T``, region 0 the plain ``C``; ``b = 0`` in both.

Each region is diagonalised once, ``A_r = V_r diag(mu_r) V_r^-1``, so a segment is the
closed form ``X(t) = Xeq_r + Re(V_r (w * exp(mu_r t)))``.  Regions with the modal
damping ``beta*K`` are diagonalised analytically from the undamped modes; only the
Heaviside region with the extra tip damping needs a numerical eigen-decomposition.

Everything here is private plumbing for :mod:`saf_core.simulate` (array layout chosen
for the compiled kernel in :mod:`saf_core._kernel`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .chain import Chain
from .forcing import HeavisideForcing, SignForcing

#: Samples of the switching function per period of the fastest eigenvalue: a sum of
#: damped sinusoids has at most one zero and one extremum per eighth of its fastest
#: period (apart from grazing), so sign changes between samples locate every switch.
SAMPLES_PER_PERIOD = 8
#: Region matrices whose eigenvector matrix is worse conditioned than this are treated
#: as defective (repeated eigenvalues) -- the closed form would lose all accuracy.
MAX_EIGENVECTOR_CONDITION = 1e10


@dataclass(frozen=True, eq=False)
class SwitchedSystem:
    """Arrays describing the two linear regions (index 0: ``g < 0``, 1: ``g > 0``)."""

    n: int
    A: np.ndarray        # (2, 2n, 2n) real first-order matrices
    b: np.ndarray        # (2, 2n) real constant terms
    mu: np.ndarray       # (2, 2n) complex eigenvalues
    V: np.ndarray        # (2, 2n, 2n) complex eigenvectors (columns)
    Vinv: np.ndarray     # (2, 2n, 2n) complex
    Xeq: np.ndarray      # (2, 2n) real equilibrium of each region's affine flow
    gvec: np.ndarray     # (2n,) switching function gradient
    gconst: float
    gc: np.ndarray       # (2, 2n, 3) complex: g^(k)(t) = geq_r*[k==0] + Re sum gc[r,:,k] z
    geq: np.ndarray      # (2,) g at the region equilibrium
    T: np.ndarray        # (2, 2n, 2n) complex: coefficients after leaving region r
    shift: np.ndarray    # (2, 2n) complex: ... w_new = T[r] @ z + shift[r]
    same_matrix: bool    # both regions share A (sign forcing): T is the identity
    step: float          # sampling step of the switching function
    P: np.ndarray        # (2, 2n) complex exp(mu*step)
    vnorm: float         # max column norm of V: |X - Xeq| <= vnorm * sum|z|


def _modal_region(ch: Chain):
    """Analytic eigen-decomposition of ``[[0, I], [-M^-1 K, -beta M^-1 K]]``."""
    n = ch.n
    omega = ch.omega
    phi = ch.modes
    # Roots of mu^2 + beta*w^2 mu + w^2 = 0; complex sqrt also covers overdamped modes.
    half = 0.5 * ch.beta * omega**2
    root = np.sqrt(np.asarray(half**2 - omega**2, dtype=complex))
    mu = np.concatenate([-half + root, -half - root])
    shapes = np.concatenate([phi, phi], axis=1).astype(complex)
    V = np.vstack([shapes, shapes * mu])
    return mu, V


def _numeric_region(A: np.ndarray, what: str):
    mu, V = np.linalg.eig(A)
    if np.linalg.cond(V) > MAX_EIGENVECTOR_CONDITION:
        raise ValueError(f"`forcing` makes the {what} region matrix (nearly) defective "
                         "(repeated eigenvalues); the closed-form propagation does not apply")
    return mu.astype(complex), V.astype(complex)


def build_switched_system(ch: Chain, forcing) -> SwitchedSystem:
    """Region matrices, eigen-decompositions and switching data for ``(ch, forcing)``."""
    if not isinstance(ch, Chain):
        raise ValueError(f"`chain` must be a saf_core.Chain, got {type(ch).__name__}")
    n = ch.n
    minv = 1.0 / ch.masses
    A0 = np.zeros((2 * n, 2 * n))
    A0[:n, n:] = np.eye(n)
    A0[n:, :n] = -minv[:, None] * ch.K
    A0[n:, n:] = -minv[:, None] * ch.C
    mu_m, V_m = _modal_region(ch)
    gvec = np.zeros(2 * n)
    if isinstance(forcing, SignForcing):
        A = np.stack([A0, A0])
        tip_force = np.zeros((2, 2 * n))
        tip_force[1, 2 * n - 1] = forcing.eps * minv[-1]
        tip_force[0, 2 * n - 1] = -forcing.eps * minv[-1]
        b = tip_force
        mu = np.stack([mu_m, mu_m])
        V = np.stack([V_m, V_m])
        gvec[2 * n - 1] = 1.0          # g = v_n
        gconst = 0.0
        same = True
    elif isinstance(forcing, HeavisideForcing):
        A1 = A0.copy()
        A1[2 * n - 1, 2 * n - 1] += forcing.eps * minv[-1]
        A = np.stack([A0, A1])
        b = np.zeros((2, 2 * n))
        mu_1, V_1 = _numeric_region(A1, "energy-supplying (x_n > -x0)")
        mu = np.stack([mu_m, mu_1])
        V = np.stack([V_m, V_1])
        gvec[n - 1] = 1.0              # g = x_n + x0
        gconst = forcing.x0
        same = False
    else:
        raise ValueError("`forcing` must be a SignForcing or HeavisideForcing, "
                         f"got {type(forcing).__name__}")
    Vinv = np.linalg.inv(V)
    # Equilibrium of Xdot = A X + b (A is invertible: K is positive definite).
    Xeq = np.stack([-np.linalg.solve(A[r], b[r]) for r in range(2)])
    gcv = np.einsum("j,rjk->rk", gvec, V)
    gc = np.stack([gcv, gcv * mu, gcv * mu**2], axis=-1)
    geq = Xeq @ gvec + gconst
    T = np.stack([Vinv[1 - r] @ V[r] for r in range(2)])
    if same:
        T = np.stack([np.eye(2 * n, dtype=complex)] * 2)
    shift = np.stack([Vinv[1 - r] @ (Xeq[r] - Xeq[1 - r]) for r in range(2)]).astype(complex)
    fastest = float(np.max(np.abs(mu)))
    step = 2 * np.pi / fastest / SAMPLES_PER_PERIOD
    P = np.exp(mu * step)
    vnorm = float(np.max(np.linalg.norm(V, axis=1)))
    return SwitchedSystem(n=n, A=A, b=b, mu=mu, V=V, Vinv=Vinv, Xeq=Xeq, gvec=gvec,
                          gconst=float(gconst), gc=np.ascontiguousarray(gc), geq=geq, T=T,
                          shift=shift, same_matrix=same, step=step, P=P, vnorm=vnorm)


def evaluate_segments(sys: SwitchedSystem, t_start, X_start, region, t):
    """States at times ``t`` (1-D) given segment starts ``t_start`` (sorted), their
    states ``X_start`` (k, 2n) and regions; each ``t`` uses the last segment starting
    at or before it."""
    t = np.asarray(t, float)
    idx = np.clip(np.searchsorted(t_start, t, side="right") - 1, 0, len(t_start) - 1)
    r = region[idx]
    w = np.einsum("kij,kj->ki", sys.Vinv[r], X_start[idx] - sys.Xeq[r])
    z = w * np.exp(sys.mu[r] * (t - t_start[idx])[:, None])
    return sys.Xeq[r] + np.einsum("kij,kj->ki", sys.V[r], z).real
