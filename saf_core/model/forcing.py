"""The two discontinuous tip forces studied in the paper.

* :class:`SignForcing` -- relay feedback ``f = eps*sign(xdot_n)`` (Section 2).
* :class:`HeavisideForcing` -- switched negative damping ``f = eps*xdot_n*H(x0 + x_n)``
  (Section 3, Appendix C).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._util.validation import as_finite_scalar, as_positive_scalar


@dataclass(frozen=True)
class SignForcing:
    """Relay force ``eps*sign(xdot_n)`` on the end mass.

    Parameters
    ----------
    eps : float
        Force magnitude, positive (a negative value would be Coulomb friction).

    Examples
    --------
    >>> import saf_core as saf
    >>> float(saf.SignForcing(eps=0.02).force(x_tip=0.0, v_tip=-1.0))
    -0.02
    """

    eps: float

    def __post_init__(self):
        object.__setattr__(self, "eps", as_positive_scalar(self.eps, "eps"))

    def force(self, x_tip, v_tip):
        """Tip force for tip displacement/velocity (vectorised)."""
        return self.eps * np.sign(v_tip)


@dataclass(frozen=True)
class HeavisideForcing:
    """Switched negative damping ``eps*xdot_n*H(x0 + x_n)`` on the end mass.

    Parameters
    ----------
    eps : float
        Negative-damping strength, positive.
    x0 : float
        Offset of the switching surface ``x_n = -x0``; ``x0 > 0`` puts the static
        equilibrium inside the energy-supplying region (Appendix C).

    Examples
    --------
    >>> import saf_core as saf
    >>> float(saf.HeavisideForcing(eps=0.05, x0=0.03).force(x_tip=0.0, v_tip=2.0))
    0.1
    """

    eps: float
    x0: float

    def __post_init__(self):
        object.__setattr__(self, "eps", as_positive_scalar(self.eps, "eps"))
        object.__setattr__(self, "x0", as_finite_scalar(self.x0, "x0"))

    def force(self, x_tip, v_tip):
        """Tip force for tip displacement/velocity (vectorised); ``H(0) = 1``."""
        return self.eps * np.asarray(v_tip) * (np.asarray(self.x0 + x_tip) >= 0)


def sign_cycle_amplitudes(chain, eps: float) -> np.ndarray:
    """Single-mode limit-cycle amplitudes under sign forcing, ``A_k* = 4 eps Phi_nk /
    (beta pi omega_k^3)`` (eqs. 6-7), for any ``chain`` with ``tip``, ``omega``, ``beta``.

    Lives here, below both the critical-point analysis and the simulator, which use it.

    Examples
    --------
    >>> import saf_core as saf
    >>> round(float(sign_cycle_amplitudes(saf.Chain([1.0], [1.0], beta=0.02), 0.02)[0]) * np.pi, 12)
    4.0
    """
    return 4 * eps * chain.tip / (chain.beta * np.pi * chain.omega**3)


def forcing_scale(chain, forcing) -> float:
    """Natural amplitude scale of the forcing (physical displacement units).

    Sign forcing: the largest single-mode amplitude :func:`sign_cycle_amplitudes` times the
    largest mode-shape entry; Heaviside: ``|x0|``."""
    if isinstance(forcing, SignForcing):
        return float(np.max(sign_cycle_amplitudes(chain, forcing.eps)) * np.max(np.abs(chain.modes)))
    return abs(float(getattr(forcing, "x0", 0.0)))
