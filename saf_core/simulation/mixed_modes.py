"""Steady mixed-mode motion: the part of each passive mode that is not forced by the cycle.

On a single-mode limit cycle of mode ``k`` the tip force is periodic with the cycle's
frequency ``Omega`` (close to ``omega_k``), and every other mode ``j`` follows it: its
modal coordinate is the steady response of a damped linear oscillator to that
periodic force, a function of the phase of mode ``k`` alone.  A state whose passive
modes also carry a *free* oscillation -- at their own frequencies ``omega_j``, not at
harmonics of ``Omega`` -- is not on that cycle, however close ``A_k`` is to ``A_k*``:
it is a mixed-mode (in general quasi-periodic) motion.  The paper finds no stable
motion of that kind; the simulated maps do (issue #18).

:func:`free_amplitudes` splits a state into the two parts.  From the state, mode
``k``'s amplitude ``A`` and phase ``theta`` (``y_k = A cos theta``,
``ydot_k = -omega_k A sin theta``); the tip force over one period as a function of
that phase, with the tip displacement and velocity of the mode-``k`` motion plus the
passive modes' forced response (a fixed point, iterated :data:`PHASE_ITERATIONS`
times: the passive modes move the switching instants); the forced response of mode
``j`` from the force's Fourier coefficients ``c_m`` at the harmonics ``m Omega``,
``y_j = sum_m Phi_nj c_m e^{i m theta} / (omega_j^2 - (m Omega)^2 + i beta omega_j^2
m Omega)``; and the rest, ``y_j - y_j^forced``, measured like a modal amplitude,
``sqrt(y^2 + (ydot/omega_j)^2)``.  On the cycles of the committed maps' chains the
rest is below 1.5 % of the dominant mode's tip velocity (near 1:1 pairs included, when
``Omega`` is the measured frequency); on the steady mixed motion of the sign map's cell
(q1, q2) = (2.15, 0.65) it is about 50 % (``tests/test_mixed_modes.py``).

:func:`tip_velocity_shares` turns that into the quantity the basin labels use: the
free tip-velocity amplitude ``|Phi_nj| omega_j A_j^free`` of each passive mode relative
to the dominant mode's ``|Phi_nk| omega_k A_k`` (the tip velocity is what switches the
relay).  A share above :data:`MIXED_SHARE` makes the state *mixed*
(:data:`MIXED`), see :class:`saf_core.LimitCycleLabeller`.
"""
from __future__ import annotations

import numpy as np

from ..model.forcing import SignForcing

#: Basin label of steady mixed-mode motion (see :class:`saf_core.LimitCycleLabeller`).
MIXED = -2
#: A passive mode whose free tip-velocity amplitude exceeds this share of the dominant
#: mode's makes a state mixed.  Measured on the committed maps' chains (issue #18):
#: on single-mode cycles, locked 1:1 pairs included, the share stays below 0.015; on
#: the mixed motion of cell (2.15, 0.65) it is 0.5.
MIXED_SHARE = 0.1
#: Phase samples of one period of the tip force (its harmonics up to half of this).
N_PHASE = 128
#: Fixed-point iterations of the switching instants (the passive modes' share of the
#: tip motion moves them); three bring the rest on near-1:1 locked cycles from 15 % to
#: 1 % of the dominant tip velocity.
PHASE_ITERATIONS = 3


def _tip_force(forcing, x_tip, v_tip):
    if isinstance(forcing, SignForcing):
        return forcing.eps * np.sign(v_tip)
    return forcing.eps * v_tip * (forcing.x0 + x_tip > 0)


def free_amplitudes(chain, forcing, y, ydot, mode: int, frequency) -> np.ndarray:
    """Free-oscillation amplitude of every mode about the forced response to mode ``mode``.

    Parameters
    ----------
    chain : Chain
    forcing : SignForcing or HeavisideForcing
    y, ydot : ndarray (k, n)
        Modal coordinates and velocities of ``k`` states.
    mode : int
        1-based mode whose cycle is assumed to drive the others.
    frequency : array_like (k,)
        The cycle's angular frequency per state (the measured one; NaN: ``omega_k``).

    Returns
    -------
    ndarray (k, n)
        ``A_j^free`` for ``j != mode`` (see the module notes); column ``mode`` holds
        mode ``mode``'s own amplitude ``A``.

    Examples
    --------
    >>> import numpy as np, saf_core as saf
    >>> from saf_core.simulation.mixed_modes import free_amplitudes
    >>> ch = saf.design_for_q([0.15, 0.15], beta=0.02, screen="off")
    >>> A = saf.axial_amplitudes(ch, saf.SignForcing(0.02))
    >>> y, yd = np.array([[A[0], 0, 0]]), np.zeros((1, 3))
    >>> free_amplitudes(ch, saf.SignForcing(0.02), y, yd, 1, [np.nan]).shape
    (1, 3)
    """
    y = np.atleast_2d(np.asarray(y, float))
    ydot = np.atleast_2d(np.asarray(ydot, float))
    k = int(mode) - 1
    w, tip, n = chain.omega, chain.tip, chain.n
    Omega = np.broadcast_to(np.asarray(frequency, float), (y.shape[0],)).copy()
    Omega[~np.isfinite(Omega) | (Omega <= 0)] = w[k]
    A = np.hypot(y[:, k], ydot[:, k] / w[k])
    theta = np.arctan2(-ydot[:, k] / w[k], y[:, k])
    grid = 2 * np.pi * np.arange(N_PHASE) / N_PHASE
    m = np.arange(N_PHASE // 2 + 1)
    wf = m[None, :] * Omega[:, None]
    passive = [j for j in range(n) if j != k]
    # receptance of each passive mode at the harmonics, times its tip entry
    H = {j: tip[j] / (w[j] ** 2 - wf ** 2 + 1j * chain.beta * w[j] ** 2 * wf) for j in passive}
    x_tip = tip[k] * A[:, None] * np.cos(grid)[None, :]
    v_tip = -tip[k] * w[k] * A[:, None] * np.sin(grid)[None, :]
    dx, dv = 0.0, 0.0
    for _ in range(PHASE_ITERATIONS + 1):
        c = np.fft.rfft(_tip_force(forcing, x_tip + dx, v_tip + dv), axis=1) / N_PHASE
        dx = sum(tip[j] * np.fft.irfft(N_PHASE * c * H[j], n=N_PHASE, axis=1) for j in passive)
        dv = sum(tip[j] * np.fft.irfft(N_PHASE * c * H[j] * 1j * wf, n=N_PHASE, axis=1)
                 for j in passive)
    weight = np.where(m == 0, 1.0, 2.0)
    weight[-1] = 1.0 if N_PHASE % 2 == 0 else 2.0     # the Nyquist term appears once
    phase = np.exp(1j * theta[:, None] * m[None, :])
    out = np.empty_like(y)
    out[:, k] = A
    for j in passive:
        coef = weight * c * H[j] * phase
        fy = np.real(coef.sum(axis=1))
        fyd = np.real((coef * 1j * wf).sum(axis=1))
        out[:, j] = np.hypot(y[:, j] - fy, (ydot[:, j] - fyd) / w[j])
    return out


def tip_velocity_shares(chain, forcing, y, ydot, mode: int, frequency) -> np.ndarray:
    """Largest free tip-velocity amplitude of a passive mode over the dominant mode's
    (see the module notes), per state: ``(k,)``."""
    free = free_amplitudes(chain, forcing, y, ydot, mode, frequency)
    tip_v = free * chain.omega * np.abs(chain.tip)
    k = int(mode) - 1
    with np.errstate(invalid="ignore", divide="ignore"):
        shares = np.delete(tip_v, k, axis=1) / tip_v[:, [k]]
    if shares.shape[1] == 0:
        return np.zeros(tip_v.shape[0])
    return np.nan_to_num(shares.max(axis=1), nan=0.0)
