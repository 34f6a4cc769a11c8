"""Segment flows of the switched chain, read off the simulator's eigen-decompositions.

Region ``r`` (0: ``g < 0``, 1: ``g > 0``, see :mod:`saf_core.simulation.switched`) is the affine
flow ``z' = A_r z + b_r`` with ``A_r = V_r diag(mu_r) V_r^-1`` and equilibrium
``Xeq_r``.  A segment of duration ``t`` is therefore

    phi_r(t, z) = Xeq_r + e^{A_r t} (z - Xeq_r),   e^{A_r t} = Re(V_r diag(e^{mu_r t}) V_r^-1),

its derivative in the state is the matrix exponential and in time the vector field
``f_r = A_r phi + b_r``.  Nothing here is integrated numerically: these are the same
closed forms the exact simulator steps with, exposed as matrices for shooting and
monodromy.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..simulation.switched import SwitchedSystem, switched_system
from ..model.forcing import SignForcing


@dataclass(frozen=True, eq=False)
class Flow:
    """The two regions' flows and the switching function ``g(z) = gvec.z + gconst``."""

    system: SwitchedSystem
    relay: bool

    @classmethod
    def of(cls, chain, forcing) -> "Flow":
        return cls(switched_system(chain, forcing), isinstance(forcing, SignForcing))

    @property
    def dim(self) -> int:
        return 2 * self.system.n

    @property
    def gvec(self) -> np.ndarray:
        return self.system.gvec

    @property
    def surface_index(self) -> int:
        """The state coordinate that the switching surface fixes (``v_n`` or ``x_n``)."""
        return int(np.flatnonzero(self.system.gvec)[0])

    def g(self, z) -> float:
        return float(self.system.gvec @ z + self.system.gconst)

    def field(self, r: int, z) -> np.ndarray:
        return self.system.A[r] @ z + self.system.b[r]

    def expm(self, r: int, t: float) -> np.ndarray:
        s = self.system
        return ((s.V[r] * np.exp(s.mu[r] * t)) @ s.Vinv[r]).real

    def propagate(self, r: int, z, t) -> np.ndarray:
        """``phi_r(t, z)``; ``t`` scalar (state ``(2n,)``) or 1-D (states ``(len(t), 2n)``)."""
        s = self.system
        w = s.Vinv[r] @ (np.asarray(z, float) - s.Xeq[r])
        t = np.asarray(t, float)
        ez = np.exp(np.multiply.outer(t, s.mu[r])) * w
        return s.Xeq[r] + (ez @ s.V[r].T).real

    def switching_coefficients(self, r: int, z):
        """``g`` along the segment from ``z``: ``g(t) = geq + Re(sum_j c_j e^{mu_j t})``;
        returns ``(c, mu, geq)``."""
        s = self.system
        w = s.Vinv[r] @ (np.asarray(z, float) - s.Xeq[r])
        c = (s.gvec @ s.V[r]) * w
        return c, s.mu[r], float(s.gvec @ s.Xeq[r] + s.gconst)


def on_surface(flow: Flow, z) -> np.ndarray:
    """``z`` with its surface coordinate set so that ``g(z) = 0`` exactly in floating point
    (``v_n = 0``, or ``x_n = -x0``), so that a run started there starts on the surface."""
    z = np.array(z, dtype=float)
    z[flow.surface_index] = -flow.system.gconst
    return z
