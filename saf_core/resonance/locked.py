"""Results of the resonant slow flow: locked states and trajectories."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.chain import Chain
from ..averaging.slowflow import SlowFlowTrajectory


@dataclass(frozen=True, eq=False)
class LockedState:
    """A phase-locked critical point of :class:`ResonantSlowFlow`.

    Attributes
    ----------
    amplitudes : ndarray (n,)
        Modal amplitudes; only the pair's are non-zero.
    psi : float
        Locked phase combination ``r theta_j - p theta_i`` in ``[0, 2 pi)``.
    eigenvalues : ndarray (n + 1,)
        Of the Jacobian in ``(A_1..A_n, psi)``, sorted by real part.
    stable : bool
    kind : str
        ``"node"`` (stable), ``"saddle"`` or ``"source"``.
    dominant, partner : int
        1-based modes: ``dominant`` has the larger modal amplitude.
    partner_share : float
        ``A_partner / A_dominant``.
    modes, ratio : tuple
        The pair ``(i, j)`` (1-based) and ``(p, r)``.
    """

    amplitudes: np.ndarray
    psi: float
    eigenvalues: np.ndarray
    stable: bool
    kind: str
    dominant: int
    partner: int
    partner_share: float
    modes: tuple
    ratio: tuple

    @property
    def label(self) -> str:
        """``"1<2"``: the locked cycle of mode 1 carrying mode 2 along."""
        return f"{self.dominant}<{self.partner}"

    def initial_state(self, chain: Chain):
        """Physical ``(x, v)`` on this locked state: ``theta_i = 0``, ``theta_j = psi/r``."""
        i, j = (m - 1 for m in self.modes)
        theta = np.zeros(chain.n)
        theta[j] = self.psi / self.ratio[1]
        A = self.amplitudes
        return chain.from_modal(A * np.cos(theta), -chain.omega * A * np.sin(theta))

    def as_row(self) -> dict:
        """One table row: label, pair, partner share, ``psi``, kind, stability, ``A1..`` and the
        largest real part of the eigenvalues."""
        row = {"label": self.label, "dominant": self.dominant, "partner": self.partner,
               "partner_share": self.partner_share, "psi": self.psi, "kind": self.kind,
               "stable": self.stable}
        row.update({f"A{k + 1}": a for k, a in enumerate(self.amplitudes)})
        row["max_re_lambda"] = float(np.max(np.real(self.eigenvalues)))
        return row


@dataclass
class ResonantTrajectory(SlowFlowTrajectory):
    """Result of :meth:`ResonantSlowFlow.integrate`: ``t``, amplitudes ``A`` (n, len(t)), ``psi``."""

    psi: np.ndarray

    def to_frame(self):
        """Table (pandas DataFrame): ``t``, ``A1..An`` and ``psi``."""
        df = super().to_frame()
        df["psi"] = self.psi
        return df


