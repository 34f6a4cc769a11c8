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

Everything here is private plumbing for :mod:`saf_core.simulation.simulate` (array layout chosen
for the compiled kernel in :mod:`saf_core.simulation.kernel`).
"""
from __future__ import annotations

import threading
from collections import OrderedDict
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..model.checks import check_chain_forcing
from ..model.chain import Chain
from ..model.forcing import HeavisideForcing, SignForcing

#: Samples of the switching function per period of the fastest eigenvalue: a sum of
#: damped sinusoids has at most one zero and one extremum per eighth of its fastest
#: period (apart from grazing), so sign changes between samples locate every switch.
SAMPLES_PER_PERIOD = 8
#: Region matrices whose eigenvector matrix is worse conditioned than this are treated
#: as defective (repeated eigenvalues) -- the closed form would lose all accuracy.
MAX_EIGENVECTOR_CONDITION = 1e10


class KernelArrays(NamedTuple):
    """Everything :func:`saf_core.simulation.kernel.advance` reads, in the layout it expects.

    Built by :func:`kernel_arrays`; coefficient arrays keep only the propagated half
    when every eigenvalue has a conjugate partner.
    """

    mu: np.ndarray       # (2, h) propagated eigenvalues per region
    V: np.ndarray        # (2, 2n, h) eigenvectors (weight 2 folded in when halved)
    Vinv: np.ndarray     # (2, h, 2n) rows of the inverse giving the propagated coefficients
    Xeq: np.ndarray      # (2, 2n) equilibrium of each region's affine flow
    gc: np.ndarray       # (2, 3, h) switching-function coefficients of g, g', g''
    geq: np.ndarray      # (2,) g at each region's equilibrium
    TA: np.ndarray       # (2, h, h) transfer into the other region: w = TA z + TB conj(z) + shift
    TB: np.ndarray       # (2, h, h)
    shift: np.ndarray    # (2, h)
    same: bool           # both regions share A (sign forcing): transfer is a shift only
    step: float          # sampling step of the switching function
    P: np.ndarray        # (2, h) exp(mu*step), one sampling step
    vnorm: float         # bound on |X - Xeq| per unit of the kept sum|z|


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
    gvec: np.ndarray     # (2n,) switching function g = gvec.X + gconst
    gconst: float
    vnorm: float         # max column norm of V: |X - Xeq| <= vnorm * sum|z|
    kernel: KernelArrays  # what the compiled kernel reads, see kernel_arrays()


def _pair_order(mu: np.ndarray):
    """Permutation putting eigenvalues as (upper half-plane ..., their conjugates ...),
    or None when some eigenvalue is real (then no pairing)."""
    m = mu.size
    upper = np.flatnonzero(mu.imag > 0)
    if 2 * upper.size != m:
        return None
    lower = []
    for j in upper:
        k = int(np.argmin(np.abs(mu - np.conj(mu[j]))))
        lower.append(k)
    order = np.concatenate([upper, lower])
    return order if np.unique(order).size == m else None


def kernel_arrays(mu, V, Vinv, Xeq, gvec, geq, same, step, vnorm) -> KernelArrays:
    """Arrays for the kernel, halved when every eigenvalue has a conjugate partner.

    A real state has coefficients z_{j+n} = conj(z_j) on conjugate pairs, so only the
    upper half is propagated and sums are ``2 Re(...)`` over it: the weight 2 is folded
    into ``V`` and the switching coefficients, the conjugate half of the transfer
    matrix into ``TB`` (``w_new = TA z + TB conj(z) + shift``).
    """
    m = mu.shape[1]
    orders = [_pair_order(mu[r]) for r in range(2)]
    if all(o is not None for o in orders):
        half, wt = m // 2, 2.0
        mu = np.stack([mu[r][o] for r, o in enumerate(orders)])
        V = np.stack([V[r][:, o] for r, o in enumerate(orders)])
        for r in range(2):   # make the partners exact conjugates
            mu[r, half:] = np.conj(mu[r, :half])
            V[r][:, half:] = np.conj(V[r][:, :half])
        Vinv = np.linalg.inv(V)
    else:
        half, wt = m, 1.0
    T = np.stack([Vinv[1 - r] @ V[r] for r in range(2)])
    shift = np.stack([Vinv[1 - r] @ (Xeq[r] - Xeq[1 - r]) for r in range(2)]).astype(complex)
    TA = np.ascontiguousarray(T[:, :half, :half])
    TB = (np.ascontiguousarray(T[:, :half, half:]) if half < m
          else np.zeros((2, half, half), dtype=complex))
    if same:
        TA = np.stack([np.eye(half, dtype=complex)] * 2)
        TB = np.zeros_like(TA)
    gcv = np.einsum("j,rjk->rk", gvec, V)[:, :half] * wt
    muh = mu[:, :half]
    gc = np.ascontiguousarray(np.stack([gcv, gcv * muh, gcv * muh**2], axis=1))
    # sum over all coefficients of |z| = wt * sum over the kept half
    return KernelArrays(mu=np.ascontiguousarray(muh), V=np.ascontiguousarray(V[:, :, :half] * wt),
                        Vinv=np.ascontiguousarray(Vinv[:, :half, :]), Xeq=np.ascontiguousarray(Xeq),
                        gc=gc, geq=np.ascontiguousarray(geq), TA=TA, TB=TB,
                        shift=np.ascontiguousarray(shift[:, :half]), same=bool(same), step=float(step),
                        P=np.ascontiguousarray(np.exp(muh * step)), vnorm=float(vnorm * wt))


def _modal_region(ch: Chain):
    """Analytic eigen-decomposition of ``[[0, I], [-M^-1 K, -beta M^-1 K]]``."""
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


def build_switched_system(chain: Chain, forcing) -> SwitchedSystem:
    """Region matrices, eigen-decompositions and switching data for ``(ch, forcing)``."""
    check_chain_forcing(chain, forcing)
    n = chain.n
    minv = 1.0 / chain.masses
    A0 = np.zeros((2 * n, 2 * n))
    A0[:n, n:] = np.eye(n)
    A0[n:, :n] = -minv[:, None] * chain.K
    A0[n:, n:] = -minv[:, None] * chain.C
    mu_m, V_m = _modal_region(chain)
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
    else:  # HeavisideForcing: check_chain_forcing refused anything else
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
    Vinv = np.linalg.inv(V)
    # Equilibrium of Xdot = A X + b (A is invertible: K is positive definite).
    Xeq = np.stack([-np.linalg.solve(A[r], b[r]) for r in range(2)])
    geq = Xeq @ gvec + gconst
    fastest = float(np.max(np.abs(mu)))
    step = 2 * np.pi / fastest / SAMPLES_PER_PERIOD
    vnorm = float(np.max(np.linalg.norm(V, axis=1)))
    return SwitchedSystem(n=n, A=A, b=b, mu=mu, V=V, Vinv=Vinv, Xeq=Xeq, gvec=gvec,
                          gconst=float(gconst), vnorm=vnorm,
                          kernel=kernel_arrays(mu, V, Vinv, Xeq, gvec, geq, same, step, vnorm))


#: Switched systems kept by :func:`switched_system` (least recently used dropped first).
SYSTEM_CACHE_SIZE = 64
_systems: OrderedDict = OrderedDict()
_systems_lock = threading.Lock()


def switched_system(chain: Chain, forcing) -> SwitchedSystem:
    """:func:`build_switched_system`, reused per ``(chain, forcing)``.

    Building costs ~0.2 ms (eigen-decompositions, transfer matrices), as much as a
    short simulation.  Chains and forcings are frozen, so the key is their *values*
    (the bytes of the read-only mass and stiffness arrays, ``beta``, the forcing's
    type and fields): two equal chains share one system, and no object identity can
    be recycled into a wrong hit.  The returned system is shared: treat it as read-only.
    """
    if not isinstance(chain, Chain) or not isinstance(forcing, (SignForcing, HeavisideForcing)):
        return build_switched_system(chain, forcing)      # raises the argument error
    key = (chain.masses.tobytes(), chain.stiffnesses.tobytes(), chain.beta, type(forcing).__name__,
           tuple(sorted(vars(forcing).items())))
    with _systems_lock:
        found = _systems.get(key)
        if found is not None:
            _systems.move_to_end(key)
            return found
    built = build_switched_system(chain, forcing)
    with _systems_lock:
        _systems[key] = built
        while len(_systems) > SYSTEM_CACHE_SIZE:
            _systems.popitem(last=False)
    return built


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
