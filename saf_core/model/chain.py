"""The fixed-free spring--mass chain of eq. (1) and its modal data.

The chain has masses ``m_1 .. m_n``; spring ``k_1`` ties ``m_1`` to the ground and
spring ``k_j`` joins ``m_{j-1}`` to ``m_j``.  Damping is stiffness-proportional,
``C = beta * K``, so the undamped modes decouple the damped equations too.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .modal import modal_decomposition, stiffness_matrix
from .._util.validation import as_positive_scalar, as_positive_vector

#: Relative gap below which two natural frequencies count as repeated: the
#: single-frequency averaging of eq. (2) does not hold there.
REPEATED_FREQUENCY_GAP = 1e-6
#: Modal damping ratio above which "lightly damped" (and with it averaging) fails.
LIGHT_DAMPING_LIMIT = 0.1


class AveragingValidityWarning(UserWarning):
    """The chain is outside the range where first-order averaging is trustworthy."""


def q_matrix_from_ratios(q) -> np.ndarray:
    """``q_ij = q_{1j}/q_{1i}`` from the paper's ``q_j = q_{1,j+1}`` (``q_11 = 1``); ``q`` of
    shape ``(n-1, ...)`` (trailing axes: a grid of points) gives ``(n, n, ...)``."""
    q = np.asarray(q, dtype=float)
    full = np.concatenate([np.ones((1,) + q.shape[1:]), q])
    return full[None, :] / full[:, None]


@dataclass(frozen=True, eq=False)
class Chain:
    """Linear fixed-free chain with proportional damping ``C = beta*K`` (eq. 1).

    Parameters
    ----------
    masses : sequence of float
        ``m_1 .. m_n``, positive; ``m_n`` is the end (tip) mass that carries the forcing.
    stiffnesses : sequence of float
        ``k_1 .. k_n``, positive; ``k_1`` connects ``m_1`` to the ground.
    beta : float
        Stiffness-proportional damping coefficient; mode ``i`` has damping ratio
        ``beta*omega_i/2``.

    Notes
    -----
    ``modes`` is mass-normalised (``Phi.T @ M @ Phi = I``) with the sign chosen so that
    the tip entries ``Phi[n-1, i]`` are positive.  A warning of class
    :class:`AveragingValidityWarning` is issued when a mode is not lightly damped;
    (nearly) repeated frequencies raise ``ValueError``.

    Examples
    --------
    >>> import saf_core as saf
    >>> ch = saf.Chain(masses=[1, 0.05], stiffnesses=[1, 0.79], beta=0.02)
    >>> ch.n, ch.omega.round(4).tolist()
    (2, [0.9744, 4.0793])
    >>> round(float(ch.q[0]), 4)
    1.0081
    """

    masses: np.ndarray
    stiffnesses: np.ndarray
    beta: float
    _omega: np.ndarray = field(init=False, repr=False)
    _modes: np.ndarray = field(init=False, repr=False)
    #: ``("q", targets, None)`` or ``("q_tilde", targets, eps)`` for a designed chain.
    _design: tuple | None = field(init=False, repr=False, default=None)

    def __post_init__(self):
        m = as_positive_vector(self.masses, "masses")
        k = as_positive_vector(self.stiffnesses, "stiffnesses")
        if k.size != m.size:
            raise ValueError(f"`stiffnesses` must have {m.size} entries (one per mass of "
                             f"`masses`), got {k.size}")
        beta = as_positive_scalar(self.beta, "beta")
        m, k = m.copy(), k.copy()
        m.flags.writeable = k.flags.writeable = False  # a frozen chain: modal data stay valid
        object.__setattr__(self, "masses", m)
        object.__setattr__(self, "stiffnesses", k)
        object.__setattr__(self, "beta", beta)
        with np.errstate(all="ignore"):
            try:
                w2, phi = modal_decomposition(m, k)
            except (ValueError, np.linalg.LinAlgError):   # overflow to inf inside LAPACK
                w2 = phi = np.array([np.nan])
            omega = np.sqrt(w2)
            r = phi[-1] / omega
            q = (r[None, :] / r[:, None]) ** 2
            zeta = beta * omega / 2
            decay = beta * omega**2 / 2
        if not (all(np.all(np.isfinite(a)) for a in (omega, phi, q, zeta, decay))
                and np.all(w2 > 0) and np.all(phi[-1] != 0) and np.all(decay > 0)):
            raise ValueError(
                "`masses`/`stiffnesses`/`beta` give non-finite or degenerate modal data "
                f"(omega = {np.asarray(omega).tolist()}): scale them closer to 1")
        with np.errstate(all="ignore"):
            decay_times = 1 / decay
        if np.any(decay < np.finfo(float).tiny) or not np.all(np.isfinite(decay_times)):
            raise ValueError(
                f"`beta` = {self.beta!r} gives decay rates {decay.tolist()} whose decay times "
                "overflow (scale `beta` closer to 1)")
        if omega.size > 1:
            gaps = np.diff(omega) / omega[1:]
            if np.any(gaps < REPEATED_FREQUENCY_GAP):
                raise ValueError(
                    "`masses`/`stiffnesses` give (nearly) repeated natural frequencies "
                    f"{omega.tolist()}; averaging over independent modal phases needs distinct ones"
                )
        if np.any(zeta > LIGHT_DAMPING_LIMIT):
            warnings.warn(
                f"modal damping ratios {np.round(zeta, 4).tolist()} exceed {LIGHT_DAMPING_LIMIT}: "
                "first-order averaging assumes lightly damped modes (`beta` too large?)",
                AveragingValidityWarning,
                stacklevel=3,
            )
        object.__setattr__(self, "_omega", omega)
        object.__setattr__(self, "_modes", phi)

    def __repr__(self) -> str:
        return (f"Chain(masses={self.masses.tolist()}, stiffnesses={self.stiffnesses.tolist()}, "
                f"beta={self.beta})")

    # -- matrices ---------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of degrees of freedom."""
        return self.masses.size

    @cached_property
    def M(self) -> np.ndarray:
        """Mass matrix ``diag(m)``."""
        return np.diag(self.masses)

    @cached_property
    def K(self) -> np.ndarray:
        """Stiffness matrix of eq. (1)."""
        return stiffness_matrix(self.stiffnesses)

    @cached_property
    def C(self) -> np.ndarray:
        """Damping matrix ``beta*K``."""
        return self.beta * self.K

    # -- modal data -------------------------------------------------------------
    @property
    def omega(self) -> np.ndarray:
        """Natural frequencies in ascending order."""
        return self._omega.copy()

    @property
    def modes(self) -> np.ndarray:
        """Mass-normalised mode matrix ``Phi`` (columns are modes), ``Phi[n-1, i] > 0``."""
        return self._modes.copy()

    @property
    def tip(self) -> np.ndarray:
        """Tip row of the mode matrix, ``Phi[n-1, :]``: how strongly each mode feels the forcing."""
        return self._modes[-1].copy()

    @property
    def damping_ratios(self) -> np.ndarray:
        """Modal damping ratios ``beta*omega_i/2``."""
        return self.beta * self._omega / 2

    @property
    def decay_rates(self) -> np.ndarray:
        """Modal amplitude decay rates ``beta*omega_i**2/2`` (the linear part of eq. 2)."""
        return self.beta * self._omega**2 / 2

    @property
    def q_matrix(self) -> np.ndarray:
        """``q_ij = (Phi_nj*omega_i / (Phi_ni*omega_j))**2``; ``q_ij < 2`` keeps mode ``j``
        from growing at the sign-forcing limit cycle of mode ``i`` (eqs. 6-7).

        A chain designed for ``q`` (:func:`saf_core.design_for_q`) reports the targets it was designed
        for (met to 1e-10 by its modal data), so that its stability is decided exactly
        as from the ``q`` values themselves, on any machine and thread count.
        """
        if self._design is not None and self._design[0] == "q":
            return q_matrix_from_ratios(self._design[1])
        r = self.tip / self._omega
        return (r[None, :] / r[:, None]) ** 2

    @property
    def q(self) -> np.ndarray:
        """The paper's ``q_j = q_{1,j+1}``, ``j = 1..n-1`` (``q`` in 2-DOF; ``q1, q2`` in 3-DOF)."""
        return self.q_matrix[0, 1:].copy()

    def q_tilde(self, eps: float) -> np.ndarray:
        """Heaviside-forcing ratios ``q~_i = Phi_ni**2 * eps / (beta*omega_i**2)`` (Table 3).

        A chain designed for ``q~`` at this ``eps`` (:func:`saf_core.design_for_q_tilde`) reports its
        prescribed entries as the targets (met to 1e-10), free entries as computed.
        """
        eps = as_positive_scalar(eps, "eps")
        values = self.tip**2 * eps / (self.beta * self._omega**2)
        if self._design is not None and self._design[0] == "q_tilde" and self._design[2] == eps:
            targets = self._design[1]
            given = np.isfinite(targets)
            values[given] = targets[given]
        return values

    def _designed_for(self, kind: str, targets, eps=None) -> "Chain":
        """Record the design targets (see :attr:`q_matrix`); returns ``self``."""
        values = np.array([np.nan if t is None else float(t) for t in targets])
        values.flags.writeable = False
        object.__setattr__(self, "_design", (kind, values, None if eps is None else float(eps)))
        return self

    def frequency_ratio_resonances(self, tol: float = 0.02, harmonics: str = "odd") -> list[tuple[int, int, int]]:
        """Mode pairs ``(i, j, k)`` (1-based) with ``omega_j/omega_i`` within ``tol`` of ``k``.

        ``harmonics="odd"``: ``k`` odd -- the sign forcing is a square wave with odd
        harmonics only; ``"all"``: any integer -- the offset ``x0`` makes the Heaviside
        force asymmetric, with even harmonics too.  At such ratios the modes exchange
        energy in a way first-order averaging ignores.
        """
        if harmonics not in ("odd", "all"):
            raise ValueError(f"`harmonics` must be 'odd' or 'all', got {harmonics!r}")
        step = 2 if harmonics == "odd" else 1
        hits = []
        for i in range(self.n):
            for j in range(i + 1, self.n):
                ratio = self._omega[j] / self._omega[i]
                k = step * int(np.floor((ratio - 1) / step + 0.5)) + 1
                if abs(ratio / k - 1) < tol:
                    hits.append((i + 1, j + 1, k))
        return hits

    # -- coordinates ------------------------------------------------------------
    def to_modal(self, x, v):
        """Modal coordinates ``y = Phi^T M x`` and velocities of physical ``x, v`` (shape (n, ...))."""
        P = self._modes.T * self.masses
        return np.tensordot(P, np.asarray(x, float), 1), np.tensordot(P, np.asarray(v, float), 1)

    def from_modal(self, y, ydot):
        """Physical coordinates ``x = Phi y`` and velocities from modal ones (shape (n, ...))."""
        return (np.tensordot(self._modes, np.asarray(y, float), 1),
                np.tensordot(self._modes, np.asarray(ydot, float), 1))
